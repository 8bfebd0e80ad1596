"""The ensemble studies, one package each (work_precision, ladder, finite_size, large_n): its cells, its tables,
its figures, its page, and its options on the command line, behind one `Study` protocol (base.py).  The
registry of studies is `registry.STUDIES`."""
