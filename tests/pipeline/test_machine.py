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


def test_a_record_is_written_with_its_wall_time_machine_and_finish_into_a_new_folder(tmp_path):
    import json
    import time

    from dqn_btom.pipeline.machine import write_record

    started = time.perf_counter() - 2.0
    path = tmp_path / "new" / "record.json"
    record = write_record(path, {"chosen": 11.0}, started)
    assert json.loads(path.read_text()) == record and record["chosen"] == 11.0
    assert record["wall_time_s"] >= 2.0 and record["machine"] == describe() and record["finished_at"]
    from dqn_btom.pipeline.fingerprint import cpu_id, numerics

    assert record["cpu"] == cpu_id() and record["numerics"] == numerics()
