"""``python -m shellgrip ...``: the same as the ``shellgrip`` command."""

from shellgrip.cli import main

if __name__ == "__main__":
    main()
