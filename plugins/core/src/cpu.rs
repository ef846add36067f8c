//! Which vector unit the hot kernels (preprocessing, SSIM, the synthetic camera's noise) are
//! compiled for at run time. Every kernel has a portable version and versions compiled with
//! `#[target_feature]` for the units below; all versions give the same results (each kernel's
//! tests check it), so the choice changes speed only.

/// The widest vector unit of this CPU that the kernels have a version for, in increasing
/// order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum VectorUnit {
    /// No x86-64 vector extension used (other architectures, or an x86-64 CPU without AVX2 and
    /// FMA).
    Portable,
    /// AVX2 and FMA.
    Avx2Fma,
    /// AVX-512 F, BW, DQ and VL, with AVX2 and FMA.
    Avx512,
}

impl VectorUnit {
    /// Asks the CPU (the standard library caches the answer, so this is cheap per call).
    ///
    /// A kernel compiled with `#[target_feature(enable = "avx2,fma")]` may be called when this
    /// is at least [`VectorUnit::Avx2Fma`]; one compiled with
    /// `"avx512f,avx512bw,avx512dq,avx512vl,avx2,fma"` (or any subset) when it is
    /// [`VectorUnit::Avx512`].
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let avx2_fma = has!("avx2") && has!("fma");
            if avx2_fma
                && has!("avx512f")
                && has!("avx512bw")
                && has!("avx512dq")
                && has!("avx512vl")
            {
                return VectorUnit::Avx512;
            }
            if avx2_fma {
                return VectorUnit::Avx2Fma;
            }
        }
        VectorUnit::Portable
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_are_ordered_by_width_and_detection_is_stable() {
        assert!(VectorUnit::Portable < VectorUnit::Avx2Fma);
        assert!(VectorUnit::Avx2Fma < VectorUnit::Avx512);
        assert_eq!(VectorUnit::detect(), VectorUnit::detect());
        #[cfg(target_arch = "x86_64")]
        if VectorUnit::detect() >= VectorUnit::Avx2Fma {
            assert!(std::arch::is_x86_feature_detected!("avx2"));
            assert!(std::arch::is_x86_feature_detected!("fma"));
        }
    }
}
