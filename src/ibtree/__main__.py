"""``python -m ibtree``: the same command line as ``ibtree``."""

from .cli import main

if __name__ == "__main__":
    main()
