"""The numeric core: features, FFT scores and peaks, the map searcher, thread caps."""
