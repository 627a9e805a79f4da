"""``python -m spacerobot ...``: exactly the ``spacerobot`` command (same options, messages and exit status)."""

from .cli import main

if __name__ == "__main__":
    main()
