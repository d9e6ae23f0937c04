"""``silvia sweep``'s distributed side: the Dask engine, the picture and the paper's reference points.

The grid, the cell task and the table are engine-independent and live in :mod:`planner.sweep`;
this package only runs them on ``dask.distributed`` (:mod:`silvia.sweep.engine`), draws the map
(:mod:`silvia.sweep.picture`) and reads the paper's reported sequences
(:mod:`silvia.sweep.reference`)."""

__all__: list[str] = []
