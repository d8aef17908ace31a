import os
import sys

# helpers (impact.py, fakesim.py) live beside the tests
sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("OMP_NUM_THREADS", "1")
