"""One compiled specialization per kernel (issue 24: the first run's compile).

numba compiles a kernel once per argument-type signature, and a read-only array (a broadcast model's one-case
batch) or a literal flag (``True`` written at a jitted call site) is a signature of its own: each such variant of
the PRB's ``eval_case`` cost a machine's first run about 4 s of compile. Two checks, both able to fail:

- in a fresh process, the stages' paths (PRB single and batched solves, from a broadcast model too; the rod; the
  dynamic PRB; the controller) leave every kernel called from Python with one signature, none read-only (a callee
  loaded from the cache does not list its signatures, hence the second check);
- no jitted function passes a literal bool or int to another jitted function (the source, read as an AST).
"""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import json, sys
import numpy as np
sys.path.insert(0, "tests")
from _warm_numba import _catheter
from mricath_cli.physics.prb import PRBModel, layout, solve_cases
from mricath_cli.physics.rod import solve_rod
from mricath_cli.physics.control.models import PRBTipModel
from mricath_cli.physics.dynamics import CurrentsStep, DynamicPRB, Hydrodynamics, modal_analysis, simulate

cat = _catheter()
m = PRBModel.uniform(cat.tube, 3)
u = np.array([[0.04, 0.02, -0.03], [0.05, 0.01, -0.02]])
solve_cases(m, cat, u[:1]); solve_cases(m.broadcast(1), cat, u[:1]); solve_cases(m.broadcast(2), cat, u, warm_start=True)
PRBTipModel(m, cat).solve(u[0], None)
s = np.linspace(0, cat.length_mm, 5)
solve_rod(cat, u[:1], None, s); solve_rod(cat, u, None, s)
sy = DynamicPRB(layout(cat, 3, "centered"), cat, Hydrodynamics(1.0, 1.2, 1e-8, 1e-3))
simulate(sy, CurrentsStep(0.0, np.zeros(3), np.array([0.05, 0.0, 0.0])), 0.004, 0.002, "midpoint")
modal_analysis(sy, np.zeros((3, 3)), np.zeros(3))
from mricath_cli.physics.prb import _newton as N
from mricath_cli.physics.rod import _kernel as R
from mricath_cli.physics.dynamics import _kernel as D
kernels = {"solve_range": N.solve_range, "rk4_kernel": R.rk4_kernel, "run_chunk": D.run_chunk,
           "end_energy": D.end_energy, "linear_matrices": D.linear_matrices}
print(json.dumps({k: [str(sig) for sig in f.signatures] for k, f in kernels.items()}))
"""


def test_each_kernel_is_compiled_for_one_signature():
    r = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    sigs = json.loads(r.stdout.strip().splitlines()[-1])
    many = {k: v for k, v in sigs.items() if len(v) != 1}
    literal = {k: v for k, v in sigs.items() if any("Literal" in s or "readonly" in s for s in v)}
    assert not many and not literal, (many, literal)


def _njit_functions():
    """{module path: {name: FunctionDef}} of the functions decorated with numba's jit/njit in mricath_cli."""
    import ast

    out = {}
    for path in (ROOT / "mricath_cli").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and any("jit" in ast.unparse(d) for d in node.decorator_list):
                out.setdefault(path, {})[node.name] = node
    return out


def test_no_jitted_call_passes_a_literal():
    import ast

    fns = _njit_functions()
    names = {n for d in fns.values() for n in d}
    assert {"eval_case", "solve_range", "rk4_kernel", "contact_force"} <= names  # the walk sees the kernels
    bad = []
    for path, d in fns.items():
        for fname, node in d.items():
            for call in ast.walk(node):
                if isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id in names:
                    for a in call.args:
                        if isinstance(a, ast.Constant) and isinstance(a.value, (bool, int)):
                            bad.append(f"{path.relative_to(ROOT)}:{call.lineno} {fname} → {call.func.id}({a.value!r})")
    assert not bad, bad
