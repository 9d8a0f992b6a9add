import sys

from .cli import main

if __name__ == "__main__":      # `python -m pidac`; importing the module (the API pages do) runs nothing
    sys.exit(main())
