"""The numerics fingerprint: the same on one machine, and any rounding difference changes it."""

import numpy as np

from dqn_btom.pipeline.fingerprint import _digest, cpu_id, numerics

CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 26
model\t\t: 2
model name\t: AMD EPYC
stepping\t: 1
cache size\t: 1024 KB

processor\t: 1
vendor_id\t: GenuineIntel
cpu family\t: 6
"""


def test_the_cpu_id_reads_the_first_processor_and_names_its_family_model_stepping_and_cache():
    assert cpu_id(CPUINFO) == "AuthenticAMD family 26 model 2 stepping 1, 1024 KB cache"
    no_cache = CPUINFO.replace("cache size\t: 1024 KB\n", "")
    assert cpu_id(no_cache) == "AuthenticAMD family 26 model 2 stepping 1"
    assert cpu_id("model name\t: Some CPU\n") == "unknown"  # no family: the line does not guess one


def test_the_numerics_are_the_same_twice_in_one_process():
    first = numerics()
    assert first == numerics()
    assert set(first) == {"render", "forward", "update"}
    assert all(len(v) == 12 and int(v, 16) >= 0 for v in first.values())
    assert len(set(first.values())) == 3


def test_one_rounding_step_anywhere_changes_the_digest():
    values = np.linspace(0.0, 1.0, 1000, dtype=np.float32)
    nudged = values.copy()
    nudged[517] = np.nextafter(nudged[517], np.float32(2.0))
    assert _digest(values) == _digest(values.copy())
    assert _digest(values) != _digest(nudged)
    assert _digest(values, values) != _digest(values)  # every array counts
