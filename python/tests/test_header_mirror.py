"""The few things the package mirrors from include/layered.h still match it: the status
names and the layouts of LayeredError, LayeredSample and LayeredEvalStats."""

import re

from conftest import REPO
from layered import _lib

HEADER = (REPO / "include" / "layered.h").read_text()


def fields(struct):
    end = HEADER.index("} %s;" % struct)
    body = HEADER[HEADER.rindex("typedef struct {", 0, end):end]
    code = "\n".join(line for line in body.splitlines()[1:]
                     if not line.strip().startswith("//"))
    return re.findall(r"(\w+)(?:\[\w+\])?;", code)


def test_status_names():
    names = re.findall(r"LAYERED_STATUS_(\w+) = (\d+)", HEADER)
    assert [(n, int(v)) for n, v in names] == [(n, i) for i, n in enumerate(_lib.STATUS_NAMES)]


def test_struct_layouts():
    assert fields("LayeredError") == [f for f, _ in _lib.Error._fields_]
    assert fields("LayeredSample") == list(_lib.SAMPLE_DTYPE.names)
    assert fields("LayeredEvalStats") == list(_lib.STATS_DTYPE.names)
    assert re.findall(r"LAYERED_ESTIMATOR_(\w+) = (\d+)", HEADER) == [
        (n.upper(), str(i)) for i, n in enumerate(_lib.ESTIMATORS)]
