import pytest

from dqn_btom.dqn.precision import for_training, native_bfloat16, resolve, trainable_precisions

WITH = "processor\t: 0\nflags\t\t: fpu sse avx512f avx512_bf16 amx_tile\n"
WITHOUT = "processor\t: 0\nflags\t\t: fpu sse avx2 avx512f\n"


def test_native_bfloat16_is_read_from_the_cpu_flags():
    assert native_bfloat16(WITH) and not native_bfloat16(WITHOUT)
    assert native_bfloat16("flags : amx_bf16 amx_tile") and not native_bfloat16("")


@pytest.mark.parametrize(("native", "expected"), [(True, "bfloat16"), (False, "float32")])
def test_auto_picks_bfloat16_only_where_it_is_native(native, expected):
    assert resolve("auto", native) == expected
    assert for_training("auto", native) == expected
    assert resolve("float32", native) == "float32" and resolve("bfloat16", native) == "bfloat16"


@pytest.mark.parametrize("native", [True, False])
def test_the_trainable_precisions_are_float32_and_native_bfloat16(monkeypatch, native):
    monkeypatch.setattr("dqn_btom.dqn.precision.native_bfloat16", lambda: native)
    assert trainable_precisions() == (("float32", "bfloat16") if native else ("float32",))
    assert [for_training(p, native) for p in trainable_precisions()] == list(trainable_precisions())


def test_training_in_emulated_bfloat16_is_refused_in_one_line():
    with pytest.raises(ValueError, match="needs a CPU with native bfloat16") as error:
        for_training("bfloat16", native=False)
    assert "\n" not in str(error.value)
    assert for_training("bfloat16", native=True) == "bfloat16"


def test_an_unknown_precision_is_refused():
    with pytest.raises(ValueError, match="float32, bfloat16, auto"):
        resolve("float16")
