"""Where the checkout's folders are, for every test."""
import os

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GRAPHS = os.path.join(REPO, "graphs")
