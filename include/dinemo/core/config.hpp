#pragma once
/// \file
/// Build mode of the library: header-only (the default) or against the compiled libraries.
///
/// Header-only: every definition is in the headers, as `inline` functions and templates, and a
/// consumer links nothing but Eigen (and the OpenBLAS of core/gemm.hpp).
///
/// Static (`DINEMO_STATIC_LIBRARY`, defined for every user of `dinemo::dinemo_static` and
/// `dinemo::ceres_static`): the headers still declare everything, but the heavy implementation
/// files (`*.ipp` beside their headers) are not included. Their non-template functions are
/// compiled once into the library, and the templates are instantiated there for the common
/// configurations, which the headers declare `extern template`. A consumer that needs another
/// configuration (a fixed feature dimension, say) includes the `.ipp` itself in one of its
/// translation units; its other units still link against the library's instances.

/// Marks a non-template function defined in an `.ipp`: `inline` header-only, external (defined
/// once, in the static library) otherwise.
#if defined(DINEMO_STATIC_LIBRARY)
#define DINEMO_INLINE
#else
#define DINEMO_INLINE inline
#endif
