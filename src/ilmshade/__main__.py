"""``python -m ilmshade``: the command line, as the ``ilmshade`` script runs it."""

from ilmshade.cli import main

if __name__ == "__main__":
    main(prog_name="ilmshade")
