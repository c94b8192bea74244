"""``python -m analysis``: the ``bsrvh`` command line."""

from analysis.cli import entry

if __name__ == "__main__":
    entry()
