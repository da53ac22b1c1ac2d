import platform

from dqn_btom.pipeline.machine import cores, cpu_model, describe


def test_the_machine_line_names_the_cpu_model_the_cores_and_python():
    line = describe()
    assert cpu_model() and cpu_model() in line
    assert f"{cores()} cores" in line and platform.python_version() in line and cores() >= 1
