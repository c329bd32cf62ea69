import os
import sys
from pathlib import Path

# Nothing may come from a model hub: the sentence model loads from its package's files.
# Set before anything imports huggingface_hub, so a stray download fails loudly here.
os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["TRANSFORMERS_OFFLINE"] = "1"

import py_trees
import pytest

# The loop oracle lives beside the tests, not in the package.
sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(autouse=True)
def _fresh_blackboard():
    """py_trees keeps one blackboard per process: every test starts and ends with it empty."""
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()
