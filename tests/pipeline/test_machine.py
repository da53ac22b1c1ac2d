import platform

from dqn_btom.pipeline.machine import cores, cpu_model, describe, vector_units


def test_the_machine_line_names_the_cpu_model_the_cores_and_python():
    line = describe()
    assert cpu_model() and cpu_model() in line
    assert f"{cores()} cores" in line and platform.python_version() in line and cores() >= 1


def test_the_machine_line_tells_cpu_generations_apart_by_their_vector_units():
    assert vector_units("flags\t: fpu sse2 avx avx2 fma") == "AVX2"
    assert vector_units("flags : avx2 avx512f avx512_bf16") == "AVX-512, BF16"
    assert vector_units("flags : avx2 avx512f avx512_bf16 amx_bf16 amx_tile") == "AVX-512, BF16 + AMX"
    assert vector_units("flags : sse2") == "no AVX2" and vector_units("") == "no AVX2"
    assert vector_units() in describe()
