"""Compiled per-knot derivative kernels: casadi-generated C, built once, kept on disk.

IPOPT spends most of a solve evaluating the NLP's derivatives, and most of that in the per-knot
Hessian and Jacobian blocks of the centroidal dynamics (the CAM row h - A(q) qd) and of the
AAKD torque (knot_terms.py): 40-155 k SX instructions each, interpreted by casadi's virtual
machine at every iteration. The same algorithm as C evaluates the dynamics Hessian ~6x faster,
with the same operations in the same order (no fused multiply-add on the default x86-64
target), so a solve takes the same path to the same plan, bit for bit.

A kernel is a shared library named by the function and a SHA-256 over its serialised
algorithm, casadi's version and the compiler's command: any change to the model, the
formulation or the tools is another file, never a stale one. Libraries are written atomically
(a temporary file, then a rename), so processes that build the same kernel at once (the tests'
workers) and a killed build leave no torn file. ``scripts/setup.sh`` builds every motion's
kernels (``python3 -m humanoid_planner.kernels --if-stale``); a kernel still missing when a
problem is built is compiled then (5-25 s each, once).

The folder is ``$HUMANOID_KERNEL_CACHE`` (scripts/env.sh: build/planner_kernels of the clone);
empty or unset, or without a C compiler, the blocks stay in casadi's virtual machine (the same
values, slower).
"""

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile

import casadi as cs

COMPILER = 'gcc'
# -O0: the dynamics Hessian 5.8x the VM at 20 s of compile; -O1 is 14x but its register
# allocation over one 150 k-line function takes 1-3 min per block, more than it ever saves here.
COMPILE_FLAGS = ('-O0', '-shared', '-fPIC')
# Blocks below this many instructions stay in the VM: a call into a library costs as much.
MIN_INSTRUCTIONS = 2000
ENVIRONMENT_VARIABLE = 'HUMANOID_KERNEL_CACHE'


class KernelCache:
    """A folder of compiled kernels; ``kernel(fn)`` is ``fn`` or its compiled twin."""

    def __init__(self, directory, compiler=COMPILER, log=None, min_instructions=MIN_INSTRUCTIONS):
        if not directory:
            raise ValueError('KernelCache needs a folder')
        self.directory = os.path.abspath(directory)
        self.compiler = shutil.which(compiler)
        self.min_instructions = int(min_instructions)
        self._log = log or (lambda message: print(message, file=sys.stderr, flush=True))
        self.compiled = 0      # kernels compiled by this process
        self.loaded = 0        # kernels read from the folder
        self.used = set()      # library paths this process compiled or read
        if self.compiler is None:
            self._log(f'kernels: no C compiler {compiler!r} on PATH; the planner\'s derivative '
                      'blocks stay in casadi\'s virtual machine (correct, slower)')

    @classmethod
    def from_environment(cls, log=None):
        """The cache of $HUMANOID_KERNEL_CACHE, or None when it is empty or unset."""
        directory = os.environ.get(ENVIRONMENT_VARIABLE, '')
        return cls(directory, log=log) if directory else None

    def key(self, fn):
        """SHA-256 hex of the function's algorithm, casadi's version and the compile command."""
        digest = hashlib.sha256()
        digest.update(fn.serialize().encode())
        digest.update(cs.__version__.encode())
        digest.update(' '.join((COMPILER,) + COMPILE_FLAGS).encode())
        return digest.hexdigest()

    def path(self, fn):
        return os.path.join(self.directory, f'{fn.name()}_{self.key(fn)[:24]}.so')

    def kernel(self, fn):
        """fn compiled (read from the folder, or built into it now); fn itself if it is small
        or there is no compiler."""
        if self.compiler is None or fn.n_instructions() < self.min_instructions:
            return fn
        path = self.path(fn)
        self.used.add(path)
        if os.path.exists(path):
            self.loaded += 1
        else:
            self._build(fn, path)
            self.compiled += 1
        return cs.external(fn.name(), path)

    def _build(self, fn, path):
        os.makedirs(self.directory, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=self.directory, prefix='.build-') as work:
            source = f'{fn.name()}.c'
            # casadi writes the file into the working directory.
            generator = cs.CodeGenerator(source, {'with_header': False})
            generator.add(fn)
            generator.generate(work + os.sep)
            library = os.path.join(work, os.path.basename(path))
            command = [self.compiler, *COMPILE_FLAGS, '-o', library, os.path.join(work, source)]
            result = subprocess.run(command, capture_output=True, text=True, check=False)
            if result.returncode != 0:
                raise RuntimeError(f'kernels: {" ".join(command)} failed:\n{result.stderr}')
            os.replace(library, path)


def _build_sequence(motions, modes):
    """(compiled, loaded, used paths) after building these motions' problems (one process)."""
    from humanoid_planner.planner import Planner, PlannerSettings
    cache = KernelCache.from_environment()
    planner = Planner(PlannerSettings(), warm_start=False, kernel_cache=cache)
    for motion in motions:
        task, _ = planner.validate(motion)
        for mode in modes:
            planner.problem(task, mode)
            if mode == 'aakd':
                planner.problem(task, mode, flight_torque_cuts=True)
    return cache.compiled, cache.loaded, cache.used


# The modules that define the per-knot functions (a change elsewhere in the planner, such as
# its bounds or its orchestration, compiles nothing new).
KERNEL_SOURCES = ('kernels', 'knot_terms', 'optimizer', 'kinematics', 'layout')


def inputs_fingerprint():
    """SHA-256 hex of what the kernels are built from: the modules that define the per-knot
    functions, humanoid_description's sources and the URDF, casadi, the compile command."""
    import humanoid_description
    from humanoid_description.model import urdf_path
    from humanoid_planner.plan_cache import files_digest
    here = os.path.dirname(os.path.abspath(__file__))
    description = os.path.dirname(os.path.abspath(humanoid_description.__file__))
    paths = [os.path.join(here, f'{name}.py') for name in KERNEL_SOURCES]
    paths += sorted(os.path.join(description, name) for name in os.listdir(description)
                    if name.endswith('.py'))
    paths.append(urdf_path())
    digest = files_digest(paths)
    digest.update(cs.__version__.encode())
    digest.update(' '.join((COMPILER,) + COMPILE_FLAGS).encode())
    return digest.hexdigest()


def build_all(motions=None, modes=('aakd', 'kd'), workers=None):
    """Build the kernels of every motion's problems (both modes, and the flight-torque cut
    shape of AAKD), one process per orientation sequence: what scripts/setup.sh runs, so no
    request waits for a compiler. Returns (compiled, loaded, the library paths in use)."""
    from concurrent.futures import ProcessPoolExecutor

    from humanoid_planner.motions import MotionLibrary
    if KernelCache.from_environment() is None:
        raise SystemExit(f'kernels: ${ENVIRONMENT_VARIABLE} is empty; nothing to build')
    library = MotionLibrary.from_yaml()
    by_sequence = {}
    for motion in motions or library.names():
        by_sequence.setdefault(library.task(motion).sequence, []).append(motion)
    workers = workers or min(len(by_sequence), os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        counts = list(pool.map(_build_sequence, by_sequence.values(),
                               [modes] * len(by_sequence)))
    return (sum(c[0] for c in counts), sum(c[1] for c in counts),
            set().union(*(c[2] for c in counts)))


def main(argv=None):
    import argparse
    parser = argparse.ArgumentParser(
        description='Build the planner\'s compiled derivative kernels into '
                    f'${ENVIRONMENT_VARIABLE} (every motion, both modes).')
    parser.add_argument('motions', nargs='*', help='motions (default: all)')
    parser.add_argument('--if-stale', action='store_true',
                        help='do nothing if the folder holds a complete build of these sources')
    args = parser.parse_args(argv)
    cache = KernelCache.from_environment()
    if cache is None:
        parser.error(f'${ENVIRONMENT_VARIABLE} is empty: no folder to build the kernels in')
    stamp = os.path.join(cache.directory, f'.complete-{inputs_fingerprint()[:24]}')
    if args.if_stale and not args.motions and os.path.exists(stamp):
        print(f'kernels: up to date in {cache.directory}')
        return 0
    compiled, loaded, used = build_all(args.motions or None)
    if not args.motions and cache.compiler is not None:
        # A complete build: libraries and stamps of other sources are stale; remove them.
        for name in os.listdir(cache.directory):
            path = os.path.join(cache.directory, name)
            if (name.endswith('.so') and path not in used
                    or name.startswith('.complete-') and path != stamp):
                os.remove(path)
        with open(stamp, 'w', encoding='utf-8') as stream:
            stream.write(f'{compiled} compiled, {loaded} loaded\n')
    print(f'kernels: {compiled} compiled, {loaded} already in {cache.directory}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
