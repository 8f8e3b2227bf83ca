"""`python -m hdca_mj.cli`: the `hdca` command."""
import sys

from hdca_mj.cli import main

sys.exit(main())
