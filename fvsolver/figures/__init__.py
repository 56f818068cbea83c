"""Every figure fvsolver draws, in one place: the paper-style plots and the asymptotic
figures (``plots``), figure 6 of a full run (``full``), the transient run's time series
(``transient``) and the inference's figures 9 and 10 (``inference``). matplotlib is imported
on first use (:func:`fvsolver.figures.plots.pyplot`), so a run without figures never loads
it; every PNG is written atomically."""
