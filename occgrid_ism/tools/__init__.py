"""Command-line tools beside the nodes: offline mapping from a bag, recording, map evaluation."""
