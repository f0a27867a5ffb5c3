"""Compiled kernels (numba) for kinematics, regressors, rigid-body dynamics and control laws.

Private to :mod:`ident`: the inner loops behind :mod:`ident.regressors`,
:mod:`ident.dynamics`, :mod:`ident.control` and the simulator. They are numba functions over
plain arrays and named tuples, so that other compiled code (the simulator's integration loop)
calls them without Python overhead.

Modules
-------
- :mod:`~ident._kernels.flags`: the fast-math sets and the parallel chunk size, once.
- :mod:`~ident._kernels.tree`: :class:`~ident._kernels.tree.KinematicTree` and
  :func:`~ident._kernels.tree.pack_tree` (a robot's arrays, packed in one place),
  :class:`~ident._kernels.tree.Workspace` (one thread's scratch arrays); no numba.
- :mod:`~ident._kernels.kinematics`: per-sample poses, link motion and wrench blocks, and
  :func:`~ident._kernels.kinematics.workspace` (a thread's scratch arrays).
- :mod:`~ident._kernels.regressors`: batched base-wrench, momentum, gravity and torque
  regressors.
- :mod:`~ident._kernels.dynamics`: RNEA, mass matrix and forward dynamics, per sample and
  batched.
- :mod:`~ident._kernels.aot`: :func:`~ident._kernels.aot.kernel`, how callers run a kernel:
  compiled ahead of time when ``ident compile`` built it (:mod:`~ident._kernels.build`, the
  table :mod:`~ident._kernels.exports`), else the numba function; no numba imported until
  the JIT is needed.
- :mod:`~ident._kernels.control`: :class:`~ident._kernels.control.ControlSpec` and the
  per-sample control and adaptation laws.
- :mod:`~ident._kernels.jit`: where numba caches every kernel (ident's cache folder, named by
  the kernel sources), the first-compile event the command line turns into a one-line notice,
  and :func:`~ident._kernels.jit.canonical` (one numba type per argument kind); no numba
  imported until a kernel module is. :mod:`~ident._kernels.warm`: the recipes ``ident
  compile`` runs to fill numba's cache for each group of commands (docs/kernels.md).

Conventions
-----------
Spatial vectors are ``[linear; angular]``. Motion of link i is expressed in link i's frame at
its origin. A wrench block is a 6x10 matrix ``Y`` such that the wrench is ``Y @ pi_i`` for the
link's 10 standard parameters. Per-sample functions read row ``k`` of time-major inputs
(``q[k, :]``) and never slice: in numba an array view costs far more than the arithmetic of a
link, so every helper takes whole arrays and indices.

The reference (Slotine-Li) form evaluates, per link,
``f = I a_r + 1/2 [v x* (I v_r) + v_r x* (I v) + I (v x v_r)]`` with ``v_r = J dq_r`` and
``a_r = J ddq_r + dJ/dt dq_r``: for ``dq_r = dq`` it is Newton-Euler, and the joint torques
are ``M ddq_r + C(q, dq) dq_r + g`` with the Christoffel-consistent ``C`` (``dM/dt - 2C``
skew-symmetric): the body-level ``C_B = 1/2 [(v x*) I + I (v x) + (I v) xbar]`` is skew and
``C_B v = v x* I v``.

Parallel kernels
----------------
The body of a ``prange`` loop only calls a serial per-chunk function; it never creates a
named tuple or reads one's fields itself. numba's parfor passes mishandle named tuples of
arrays inside a parallel region (writes through their fields are lost or the compile fails,
numba issue #5872, still open in 0.68), while a plain call hands them over intact.
"""
