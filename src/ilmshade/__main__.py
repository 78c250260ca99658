"""``python -m ilmshade``: the command line, as the ``ilmshade`` script runs it."""

from ilmshade.cli import run

if __name__ == "__main__":
    run()
