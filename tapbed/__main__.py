import sys

try:
    from .cli import entry
except KeyboardInterrupt:  # Ctrl-C before the command line is even read
    sys.exit(130)

sys.exit(entry())
