"""``./run figures``: re-measure the figures the README quotes and write them into it, between markers."""
