import sys

from shared_attention.cli import main

sys.exit(main())
