"""Exit codes of the ``massgrade`` command line."""

#: The machine failed the command (disk full, read-only output) or an internal error (traceback in a log file).
EXIT_FAILED = 1
#: Bad input: the message names the file, key and value.
EXIT_BAD_INPUT = 2
#: A run was stopped by Ctrl-C or SIGTERM; the chunks recorded until then stay readable.
EXIT_INTERRUPTED = 130
