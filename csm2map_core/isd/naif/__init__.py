"""The kernel route: ISD ephemerides from NAIF kernels through spiceypy (CSPICE).

``furnish`` (load kernels in order under one process-wide lock; the kernels a label
names), ``live_pool`` (the kernel pool as the drivers' :class:`KernelPool`),
``frame_chain`` (constant and time-dependent parts of a frame chain), ``naif_source``
(:class:`NaifSource`, the kernel route's ephemeris source). Imported only when a build
takes the kernel route (spiceypy takes 0.2 s to import).
"""

__all__: list[str] = []
