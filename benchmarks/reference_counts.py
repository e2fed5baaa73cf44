"""How many reference counts the compiled time loop takes a step, by engine field.

numba reference-counts every array of a ``NamedTuple`` family each time the family is
bound to a compiled function's argument (inlined or not) and does not prune those counts
in functions the size of ``kernels.solve_cluster``: each is an atomic call
(``NRT_incref``/``NRT_decref``), and a family handed over per device or per Newton
iteration costs Net3 a fifth of its run phase (``docs/architecture.md``, "Hand a family
over once"). This benchmark counts them: it runs Net3's pump trip and valve closure under
gdb with a breakpoint on ``NRT_incref`` over the first block of steps the run hands the
compiled loop (15 steps on Net3: a block ends where a control may fire), maps each count's MemInfo
back to the engine field whose data it holds, and prints the counts a step, largest first.

    python benchmarks/reference_counts.py [--top 25]

Needs gdb on the PATH. The kernels must be compiled (run any Net3 case first) or the
compile runs under gdb too, which is slow but counts nothing (the breakpoint is set after).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

# the gdb side: stops at the target's first SIGTRAP, counts NRT_incref's MemInfo data
# pointers (MemInfo: refct, dtor, dtor_info, data, ... so data is at +24) until the second
GDB_SCRIPT = """
import collections, json, gdb
gdb.execute("set pagination off")
gdb.execute("set confirm off")
gdb.execute("handle SIGTRAP stop nopass")
gdb.execute("run")
folder = {folder!r}
address = open(folder + "/incref").read().strip()
counts = collections.Counter()

class Count(gdb.Breakpoint):
    def stop(self):
        meminfo = int(gdb.parse_and_eval("$rdi"))
        data = int(gdb.parse_and_eval(f"*(long*)({{meminfo}}+24)")) if meminfo else 0
        counts[data] += 1
        return False

point = Count("*" + address)
gdb.execute("continue")
point.delete()
json.dump(sorted(counts.items(), key=lambda kv: -kv[1]), open(folder + "/counts.json", "w"))
gdb.execute("continue")
"""


def target(folder: str) -> None:
    """The process gdb runs: Net3 compiled and warmed up, then the counted run's first
    block of steps between two SIGTRAPs; writes the engine's field names by data pointer
    and the number of steps counted."""
    import importlib.resources
    import warnings

    import numpy as np
    from numba.core.runtime.nrt import rtsys

    import hydronet
    from hydronet.transient import kernels

    warnings.simplefilter("ignore")
    path = Path(str(importlib.resources.files("hydronet.networks") / "Net3.inp"))
    net = hydronet.load(path)
    state = hydronet.steady(net)
    warm = hydronet.Transient(net, dt=0.002, duration=5.0, steady_state=state)
    warm.trip_pump("335", at=1.0).close_valve("20", 2.0, 2.0).run()
    advance = kernels.advance

    def counted(step0, n_steps, dt, engine, err):
        if n_steps == 0:
            return advance(step0, n_steps, dt, engine, err)
        names = {}
        for family_name, family in zip(engine._fields, engine, strict=True):
            for field, value in zip(family._fields, family, strict=True):
                if isinstance(value, np.ndarray):
                    names[value.ctypes.data] = f"{family_name}.{field}"
        Path(folder, "names.json").write_text(json.dumps(names))
        Path(folder, "incref").write_text(
            hex(rtsys.library.get_pointer_to_function("NRT_incref")))
        Path(folder, "steps").write_text(str(n_steps))
        kernels.advance = advance  # once
        os.kill(os.getpid(), signal.SIGTRAP)
        code = advance(step0, n_steps, dt, engine, err)
        os.kill(os.getpid(), signal.SIGTRAP)
        return code

    kernels.advance = counted
    run = hydronet.Transient(net, dt=0.002, duration=3.0, steady_state=state)
    run.trip_pump("335", at=0.01).close_valve("20", 0.02, 2.0).run()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=25)
    parser.add_argument("--target", help=argparse.SUPPRESS)  # gdb's inferior
    args = parser.parse_args()
    if args.target:
        target(args.target)
        return
    if shutil.which("gdb") is None:
        sys.exit("reference_counts: needs gdb on the PATH")
    with tempfile.TemporaryDirectory() as folder:
        script = Path(folder, "count.py")
        script.write_text(GDB_SCRIPT.format(folder=folder))
        python = os.path.realpath(sys.executable)  # gdb needs the binary, not a shim
        subprocess.run(["gdb", "-batch", "-x", str(script), "--args", python,
                        os.path.abspath(__file__), "--target", folder],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        names = json.loads(Path(folder, "names.json").read_text())
        counts = json.loads(Path(folder, "counts.json").read_text())
        steps = int(Path(folder, "steps").read_text())
    total = sum(n for _, n in counts)
    print(f"== Net3 pump trip and valve closure, dt = 2 ms, {steps} steps counted")
    print(f"   NRT_incref calls a step (each has its NRT_decref)  {total / steps:.1f}")
    for data, n in counts[:args.top]:
        print(f"   {names.get(str(data), 'a temporary (' + hex(data) + ')'):<40} "
              f"{n / steps:8.2f}")


if __name__ == "__main__":
    main()
