"""Paper reproductions: the random-polyhedra study (Figs. 3, 4) and, later, die compaction."""
