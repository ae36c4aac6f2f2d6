// VESSEL_AVX2_CLONE: a function marked with it also gets an AVX2 clone, chosen at load time
// (GCC/Clang function multi-versioning, x86-64 ELF only): 4 doubles per instruction instead of
// SSE2's 2, with no -march in the build. No FMA in that clone (the target is avx2 alone), so both
// clones perform the same IEEE operations and give the same bits on every machine. Elsewhere it
// is empty. Clang refuses it on templates: mark plain functions (a shared body can be an
// always-inline template).
#pragma once

#if defined(__x86_64__) && defined(__ELF__) && (defined(__GNUC__) || defined(__clang__))
#define VESSEL_AVX2_CLONE __attribute__((target_clones("avx2", "default")))
#else
#define VESSEL_AVX2_CLONE
#endif
