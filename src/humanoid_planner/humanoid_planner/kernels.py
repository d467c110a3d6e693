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
import numpy as np

COMPILER = 'gcc'
# -O0: the dynamics Hessian 5.8x the VM at 20 s of compile; -O1 is 14x but its register
# allocation over one 150 k-line function takes 1-3 min per block, more than it ever saves here.
COMPILE_FLAGS = ('-O0', '-shared', '-fPIC')
# Blocks below this many instructions stay in the VM: a call into a library costs as much.
MIN_INSTRUCTIONS = 2000
ENVIRONMENT_VARIABLE = 'HUMANOID_KERNEL_CACHE'
# The .npz entry that lists a library's functions, in the order derived() returns them.
_FUNCTION_NAMES = '__functions__'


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

    def key(self, source, recipe=''):
        """SHA-256 hex of a Function's algorithm, how the kernel's functions are derived from
        it (recipe), casadi's version and the compile command."""
        digest = hashlib.sha256()
        digest.update(source.serialize().encode())
        digest.update(recipe.encode())
        digest.update(cs.__version__.encode())
        digest.update(' '.join((COMPILER,) + COMPILE_FLAGS).encode())
        return digest.hexdigest()

    def path(self, name, source, recipe=''):
        """The library of the kernel called name, derived from source by recipe."""
        return os.path.join(self.directory, f'{name}_{self.key(source, recipe)[:24]}.so')

    def kernel(self, fn):
        """fn compiled (read from the folder, or built into it now); fn itself if it is small
        or there is no compiler."""
        return self.derived(fn.name(), fn, '', lambda: ([fn], {}))[0][0]

    def derived(self, name, source, recipe, build):
        """([Functions], {name: int array}) that build() derives from the Function source:
        compiled into one library, with the arrays beside it (name.npz), read back when both
        are in the folder, so a reader never runs build(); build()'s own Functions when they
        are all small or there is no compiler. recipe: what else (besides source) the result
        depends on, e.g. the deriving code."""
        if self.compiler is None:
            return build()
        library = self.path(name, source, recipe)
        arrays = library[:-len('.so')] + '.npz'
        if os.path.exists(library) and os.path.exists(arrays):
            self.used.update((library, arrays))
            self.loaded += 1
            with np.load(arrays) as stored:
                data = {key: stored[key] for key in stored.files}
            names = [str(n) for n in data.pop(_FUNCTION_NAMES)]
            return [cs.external(n, library) for n in names], data
        functions, data = build()
        if max(f.n_instructions() for f in functions) < self.min_instructions:
            return functions, data
        self._write_arrays(arrays, data, [f.name() for f in functions])
        self._build(functions, library)
        self.used.update((library, arrays))
        self.compiled += 1
        return [cs.external(f.name(), library) for f in functions], data

    def _write_arrays(self, path, data, names):
        os.makedirs(self.directory, exist_ok=True)
        descriptor, temporary = tempfile.mkstemp(dir=self.directory, prefix='.arrays-',
                                                 suffix='.npz')
        with os.fdopen(descriptor, 'wb') as stream:
            np.savez(stream, **{_FUNCTION_NAMES: np.array(names)}, **data)
        os.replace(temporary, path)

    def _build(self, functions, path):
        os.makedirs(self.directory, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=self.directory, prefix='.build-') as work:
            source = f'{functions[0].name()}.c'
            # casadi writes the file into the working directory.
            generator = cs.CodeGenerator(source, {'with_header': False})
            for fn in functions:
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
                # Every cut row: the flight-only cut shape shares these per-knot blocks.
                planner.problem(task, mode, flight_torque_cuts=True, stance_torque_cuts=True)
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
    """Build the kernels of every motion's problems (both modes, and the torque cut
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
            if (name.endswith(('.so', '.npz')) and path not in used
                    or name.startswith('.complete-') and path != stamp):
                os.remove(path)
        with open(stamp, 'w', encoding='utf-8') as stream:
            stream.write(f'{compiled} compiled, {loaded} loaded\n')
    print(f'kernels: {compiled} compiled, {loaded} already in {cache.directory}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
