"""CSV without pandas: numpy parses the common case, to the same bits as the pandas path.

:meth:`CsvTable.parse` takes ``engine="numpy"`` (numpy when the file is the common case, else
pandas) or ``engine="pandas"``; both must give the same floats (bit for bit, the sign of zero
included), the same layout and the same errors, and a Log read either way must be the same.
The cases that are not the common one (decimal commas, comments, UTF-16, quoted headers or
fields, blank lines, text) go to pandas.
"""

from __future__ import annotations

import codecs
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ident.errors import LogError
from ident.ingest import read_log, write_log
from ident.ingest.csv import table as table_module
from ident.ingest.csv.table import CsvTable
from ident.robot import datasets_dir
from tests.conftest import REPO

LOGS = datasets_dir() / "logs"
BUNDLED = sorted(LOGS.glob("*.csv"))


def _bits(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values).view(np.int64)


def _both(path, wanted=None):
    """The columns parsed by numpy (None when it declined) and by pandas."""
    table = CsvTable(path)
    wanted = list(range(len(table.columns))) if wanted is None else wanted
    fast = table._parse_numpy(wanted)
    return fast, table.parse(wanted, engine="numpy"), table.parse(wanted, engine="pandas")


def _same(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape and a.dtype == b.dtype == np.float64
    assert np.array_equal(_bits(a), _bits(b))  # bit for bit: -0.0, inf
    assert a.flags.f_contiguous and b.flags.f_contiguous
    assert not a.flags.writeable and not b.flags.writeable


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.name)
def test_every_bundled_csv_is_the_common_case_and_parses_to_the_same_bits(path):
    fast, numpy_engine, pandas_engine = _both(path)
    assert fast is not None  # numpy took it
    _same(numpy_engine, pandas_engine)


@pytest.mark.parametrize(
    "path",
    [LOGS / "planar3_excitation.csv", (LOGS / "planar3_joints.csv", LOGS / "planar3_wrench.csv")],
    ids=["wide", "pair"],
)
def test_a_log_read_without_pandas_is_the_log_read_with_it(path, monkeypatch):
    original = CsvTable.parse
    logs = {}
    for engine in ("numpy", "pandas"):
        monkeypatch.setattr(
            CsvTable, "parse", lambda self, w, engine=engine: original(self, w, engine)
        )
        logs[engine] = read_log(path)
    assert logs["numpy"].equals(logs["pandas"])
    for name in ("t", "q", "dq", "ddq", "tau", "wrench"):
        a, b = getattr(logs["numpy"], name), getattr(logs["pandas"], name)
        assert (a is None) == (b is None)
        if a is not None:
            assert np.array_equal(_bits(a), _bits(b)), name


def test_the_simulated_panda_log_and_a_random_table_parse_to_the_same_bits(tmp_path):
    from ident.robot import load_robot
    from tests.estimation.conftest import make_log

    log = make_log(load_robot("panda"), duration=2.0, wrench_noise=[0.5] * 6)
    path = tmp_path / "panda.csv"
    write_log(log, path)
    fast, a, b = _both(path)
    assert fast is not None
    _same(a, b)
    # numbers of every magnitude, -0.0, integers, repr and %.17g, %.6e text
    rng = np.random.default_rng(5)
    x = rng.normal(size=(500, 6)) * 10.0 ** rng.integers(-300, 300, size=(500, 6))
    x[::7, 1] = -0.0
    x[::5, 2] = np.round(x[::5, 2] * 0 + rng.integers(-(10**6), 10**6, size=100))
    lines = ["a,b,c,d,e,f"]
    for row in x:
        v = [float(value) for value in row]
        third = f"{v[2]:.0f}" if v[2] == int(v[2]) else repr(v[2])
        fields = [repr(v[0]), repr(v[1]), third, f"{v[3]:.17g}", f"{v[4]:.6e}"]
        lines.append(",".join([*fields, f"{v[5]:.3f}"]))
    path = tmp_path / "random.csv"
    path.write_text("\n".join(lines) + "\n")
    fast, a, b = _both(path)
    assert fast is not None
    _same(a, b)


COMMON = {
    "comma": "t,a,b\n0,1.5,-2\n0.001,3e-3,-0\n",
    "semicolon": "t;a;b\n0;1.5;-2\n0.001;3e-3;-0\n",
    "tab": "t\ta\tb\n0\t1.5\t-2\n0.001\t3e-3\t-0\n",
    "blanks": "t  a  b\n0  1.5  -2\n  0.001 3e-3   -0\n",
    "crlf": "t,a,b\r\n0,1.5,-2\r\n0.001,3e-3,-0\r\n",
    "no final newline": "t,a,b\n0,1.5,-2\n0.001,3e-3,-0",
    "padded fields": "t, a, b\n0, 1.5 ,-2\n 0.001,3e-3 , -0\n",
    "utf-8 bom": "\ufefft,a,b\n0,1.5,-2\n",
    "comment above the header": "# exported\nt,a,b\n0,1.5,-2\n",
    "header as a comment": "# t,a,b\n0,1.5,-2\n1,2,3\n",
    "infinities": "t,a,b\n0,inf,-Infinity\n1,+inf,INF\n",
    "one row": "t,a,b\n0,1,2\n",
    "blank line": "t,a,b\n0,1.5,-2\n\n1,2,3\n\n",
}
DECLINED = {
    "decimal comma": "t;a;b\n0;1,5;-2\n0,001;3e-3;-0\n",
    "comment line": "t,a,b\n0,1.5,-2\n# pause\n1,2,3\n",
    "trailing comment": "t,a,b\n0,1.5,-2 # first\n1,2,3\n",
    "quoted header": '"t","a","b"\n0,1.5,-2\n1,2,3\n',
    "quoted fields": 't,a,b\n"0","1.5","-2"\n1,2,3\n',
    "blank-only line": "t,a,b\n0,1.5,-2\n   \n1,2,3\n",
    "lone cr": "t,a,b\r0,1.5,-2\r1,2,3\r",
    "text in a read column": "t,a,b\n0,x,-2\n1,2,3\n",
    "nan": "t,a,b\n0,nan,-2\n1,2,3\n",
    "short line": "t,a,b\n0,1.5\n1,2,3\n",
    "long line": "t,a,b\n0,1.5,2,4\n1,2,3\n",
    "no rows": "t,a,b\n",
    "hex float": "t,a,b\n0,0x1p3,-2\n1,2,3\n",
    "text in a column not read": "t,a,name\n0,1.5,x\n1,2.5,y\n",
}


@pytest.mark.parametrize("name", list(COMMON))
def test_common_dialects_parse_without_pandas_to_the_same_bits(tmp_path, name):
    path = tmp_path / "x.csv"
    path.write_bytes(COMMON[name].encode("utf-8"))
    fast, a, b = _both(path)
    assert fast is not None, name
    _same(a, b)


def _outcome(table: CsvTable, wanted: list[int], engine: str):
    try:
        return table.parse(wanted, engine=engine)
    except LogError as exc:
        return str(exc)


@pytest.mark.parametrize("name", list(DECLINED))
def test_the_other_cases_go_to_pandas_with_its_results_and_errors(tmp_path, name):
    path = tmp_path / "x.csv"
    path.write_bytes(DECLINED[name].encode("utf-8"))
    try:
        table = CsvTable(path)
    except LogError:
        return  # refused at the header: no parse at all
    wanted = [0, 1] if name == "text in a column not read" else list(range(len(table.columns)))
    assert table._parse_numpy(wanted) is None, name
    a, b = _outcome(table, wanted, "numpy"), _outcome(table, wanted, "pandas")
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
    else:
        _same(a, b)


@pytest.mark.parametrize("codec", ["utf-16", "utf-32", "latin-1"])
def test_other_encodings_go_to_pandas(tmp_path, codec):
    path = tmp_path / "x.csv"
    text = "t,a,b\n0,1.5,-2\n1,2,3\n" if codec != "latin-1" else "t,a,b\n0,1.5,-2\n1,2,3 \xb0\n"
    path.write_bytes(text.encode(codec))
    table = CsvTable(path)
    wanted = [0, 1] if codec == "latin-1" else [0, 1, 2]
    assert table._parse_numpy(wanted) is None
    a, b = _outcome(table, wanted, "numpy"), _outcome(table, wanted, "pandas")
    assert (a == b) if isinstance(a, str) else np.array_equal(_bits(a), _bits(b))
    assert codecs.lookup(table.dialect.encoding).name != "utf-8" or codec == "latin-1"


def test_auto_takes_numpy_only_without_pandas_and_up_to_the_size_limit(tmp_path, monkeypatch):
    path = tmp_path / "x.csv"
    path.write_text(COMMON["comma"])
    table = CsvTable(path)
    calls = []
    original = CsvTable._parse_numpy
    monkeypatch.setattr(CsvTable, "_parse_numpy", lambda s, w: calls.append(1) or original(s, w))
    monkeypatch.delitem(sys.modules, "pandas", raising=False)
    table.parse([0, 1])
    assert calls == [1]
    monkeypatch.setattr(table_module, "NUMPY_MAX_BYTES", table.size_bytes - 1)
    table.parse([0, 1])
    assert calls == [1]  # too big for numpy: pandas
    with pytest.raises(ValueError, match="engine"):
        table.parse([0], engine="polars")


def test_reading_a_common_csv_does_not_import_pandas(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text(COMMON["comma"])
    code = (
        "import json, sys\nfrom ident.ingest.csv.table import CsvTable\n"
        f"v = CsvTable({str(path)!r}).parse([0, 1, 2])\n"
        "print(json.dumps({'pandas': 'pandas' in sys.modules, 'values': v.tolist()}))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONSTARTUP"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, env=env, timeout=300, check=True)  # fmt: skip
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out == {"pandas": False, "values": [[0.0, 1.5, -2.0], [0.001, 0.003, -0.0]]}
