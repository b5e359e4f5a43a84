"""The block API: what a block is written against."""
