"""What the rules run: one module per stage, named like its rule and its script
(``workflow/scripts/<stage>.py``), that ties the numerics of :mod:`metacirc.analysis` and
the metamodels of :mod:`metacirc.surrogates` to a study's sections and files."""
