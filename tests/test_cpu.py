"""What the benchmarks record of the CPU (tirbc/cpu.py), from /proc/cpuinfo texts."""

from tirbc.cpu import cpu_model

ZEN5 = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 26
model\t\t: 2
model name\t: AMD EPYC
flags\t\t: fpu sse sse2 avx avx2 avx512f avx512vl

processor\t: 1
vendor_id\t: GenuineIntel
cpu family\t: 6
model\t\t: 85
model name\t: another CPU
flags\t\t: fpu sse sse2 avx avx2
"""


def test_the_first_processor_is_named_with_its_family_model_and_widest_vectors():
    assert cpu_model(ZEN5) == "AMD EPYC, family 26 model 2, AVX-512"


def test_the_widest_vector_extension_is_the_one_the_flags_hold():
    avx2 = ZEN5.replace(" avx512f avx512vl", "")
    assert cpu_model(avx2).endswith(", AVX2")
    assert cpu_model(avx2.replace(" avx avx2", "")).endswith(", SSE")


def test_a_text_without_family_or_flags_keeps_the_name_alone():
    assert cpu_model("model name\t: Some CPU\n") == "Some CPU"
