import sys
from pathlib import Path

# Test helpers (corpus.py, oracle.py) import as plain modules.
sys.path.insert(0, str(Path(__file__).resolve().parent))
