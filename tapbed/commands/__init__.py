"""Sub-commands of ``tapbed``; each module defines ``register(subparsers)``."""
