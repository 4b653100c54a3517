"""Dataset cards: the README.md and preview.png a dataset carries (see :mod:`.card`)."""
