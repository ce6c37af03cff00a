"""Sub-commands of ``phoenix-hil``.

Every module in this package defines ``register(subparsers)`` which adds one (or a few)
sub-commands; :mod:`hil.cli` discovers the modules, so adding a command never edits a
shared file. A handler takes the parsed ``argparse.Namespace`` and returns an exit code.
"""
