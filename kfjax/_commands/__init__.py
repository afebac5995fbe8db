"""CLI sub-commands, one module each; see :mod:`kfjax.cli`."""
