"""``python -m twin`` runs the command line."""

from twin.cli.main import main

if __name__ == "__main__":
    main()
