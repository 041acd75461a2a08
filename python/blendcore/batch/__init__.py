"""The rig factory (issue 22): one reference rig onto thousands of heads.

``bc.batch(reference, heads, output_dir, ...)`` (and ``blendcore batch``, :mod:`blendcore.cli_batch`)
runs :func:`blendcore.transfer_rig` on every head of a folder, a glob or a manifest, on a local
process pool or Dask, and keeps a report that a rerun resumes from. One idea a file:

=================  ==============================================================================
``manifest.py``    heads and their per-head options, streamed (:class:`HeadJob`)
``settings.py``    what every head shares (:class:`BatchSettings`), where its outputs go
``worker.py``      one head in a worker (:func:`run_head`), the reference prepared once per process
``engines.py``     the local process pool, Dask, in-process: one ``run(jobs, settings)`` interface
``report.py``      rows, the CSV/JSON/journal written atomically as heads end, resume, exit codes
``checksums.py``   SHA-256 of outputs
``batch.py``       :func:`batch`, the driver
=================  ==============================================================================

Note: ``blendcore.batch`` (the attribute of the package) is the function; import the modules as
``from blendcore.batch.manifest import iter_heads``.
"""

from .batch import batch
from .manifest import HeadJob, iter_heads
from .report import BatchReport
from .settings import BatchSettings

__all__ = ["BatchReport", "BatchSettings", "HeadJob", "batch", "iter_heads"]
