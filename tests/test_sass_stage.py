"""The static-SASS reader of ``benchmarks/sass_stage.py``: which instructions it counts as the owner stage."""

import pytest
from paths import benchmark_module

SASS = """
        /*0100*/                   LDS.64 R2, [R4] ;
        /*0110*/                   BAR.SYNC.DEFER_BLOCKING 0x0 ;
        /*0120*/                   DFMA R2, R4, R6, R2 ;
        /*0130*/              @!P0 BRA 0x160 ;
        /*0140*/                   SHFL.BFLY PT, R8, R2, 0x4, 0x1f ;
        /*0150*/                   DADD R2, R2, R8 ;
        /*0160*/               @P1 STS.64 [R4], R2 ;
        /*0170*/                   BAR.SYNC.DEFER_BLOCKING 0x0 ;
        /*0180*/                   SHFL.BFLY PT, R8, R2, 0x2, 0x1f ;
        /*0190*/                   BAR.SYNC.DEFER_BLOCKING 0x0 ;
"""


def test_the_stage_is_what_lies_between_the_barriers_around_the_first_butterfly():
    mod = benchmark_module("sass_stage")
    stage = mod.stage_instructions(SASS)
    assert len(stage) == 5
    assert stage[0].startswith("DFMA") and stage[-1].startswith("@P1 STS.64")
    assert mod.opcode_counts(stage) == {"DFMA": 1, "BRA": 1, "SHFL": 1, "DADD": 1, "STS": 1}


def test_a_build_without_a_butterfly_or_barriers_is_refused():
    mod = benchmark_module("sass_stage")
    with pytest.raises(SystemExit, match="no SHFL.BFLY"):
        mod.stage_instructions(SASS.replace("SHFL.BFLY", "SHFL.IDX"))
    with pytest.raises(SystemExit, match="between two block barriers"):
        mod.stage_instructions(SASS.replace("BAR.SYNC", "NOP"))


def test_operands_name_64_bit_pairs_predicates_and_no_destination_of_a_store():
    mod = benchmark_module("sass_stage")
    assert mod._operands("DFMA R2, R4, R6, R2") == ("DFMA", ["R2", "R3"], ["R4", "R5", "R6", "R7", "R2", "R3"])
    assert mod._operands("DSETP.GE.AND P0, PT, |R144|.reuse, R88, PT")[1:] == (["P0"], ["R144", "R145", "R88", "R89"])
    assert mod._operands("@P1 STS.64 [R4+0x8], R2")[1:] == ([], ["P1", "R4", "R2", "R3"])
    assert mod._operands("LDS.64 R136, [R89]")[1:] == (["R136", "R137"], ["R89"])
    assert mod._operands("SHFL.BFLY PT, R95, R94, 0x4, 0x1f")[1:] == (["R95"], ["R94"])
    assert mod._operands("F2F.F32.F64 R5, R2")[1:] == (["R5"], ["R2", "R3"])


# two independent chains of a shared load and an FP64 result: at 30 and 8 cycles the longest dependent chain is 38,
# while one warp issuing in order waits at the first DFMA, so the second load issues at cycle 31 and its DFMA ends
# at 69
CHAINS = ["LDS.64 R2, [R10]", "DFMA R4, R2, R2, R2", "LDS.64 R12, [R11]", "DFMA R14, R12, R12, R12"]


def test_the_dependent_chain_and_the_in_order_warp():
    mod = benchmark_module("sass_stage")
    lat = dict(mod.LATENCY, lds=30, fp64=8)
    assert mod.dependency_chain(CHAINS, lat) == (38, {"lds": 1, "fp64": 1})
    assert mod.in_order_cycles(CHAINS, lat) == 69
    # the second chain fed by the first: one chain of 76 either way
    fed = CHAINS[:2] + ["LDS.64 R12, [R4]", "DFMA R14, R12, R12, R12"]
    assert mod.dependency_chain(fed, lat) == (76, {"lds": 2, "fp64": 2})
    assert mod.in_order_cycles(fed, lat) == 76
    # FP64 instructions one every 2 cycles: eight independent DADDs end at 2 * 7 + 8
    assert mod.in_order_cycles([f"DADD R{2 * k + 20}, R2, R4" for k in range(8)], lat) == 22
