//! The instruction sets the kernels are written for, detected once for the whole process.
//! `VO_ISA=generic|avx2|avx512` lowers the choice (for tests and comparisons) in every crate
//! alike; it never raises it past what the CPU has.

/// Kernel families, in order: each runs where the ones before it do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// Portable Rust: the oracle the others are tested against.
    Generic,
    /// AVX2 + FMA + F16C (every CPU with AVX2 that this project met has all three).
    Avx2,
    /// AVX-512F on top of [`Isa::Avx2`].
    Avx512,
}

impl Isa {
    /// What the CPU has.
    pub fn best() -> Isa {
        static BEST: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| {
            #[cfg(target_arch = "x86_64")]
            {
                let avx2 = std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                    && std::arch::is_x86_feature_detected!("f16c");
                if avx2 && std::arch::is_x86_feature_detected!("avx512f") {
                    return Isa::Avx512;
                }
                if avx2 {
                    return Isa::Avx2;
                }
            }
            Isa::Generic
        })
    }

    /// What the kernels use: [`Isa::best`], or less where `VO_ISA` asks for less.
    pub fn selected() -> Isa {
        static SELECTED: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *SELECTED.get_or_init(|| {
            let forced = std::env::var("VO_ISA").ok().and_then(|v| v.parse::<Isa>().ok());
            forced.map_or(Self::best(), |f| f.min(Self::best()))
        })
    }

    /// Whether this CPU can run `self`'s kernels (tests compare every family it has).
    pub fn available(self) -> bool {
        self <= Self::best()
    }

    /// Whether the kernels may use `self` (available, and not ruled out by `VO_ISA`).
    pub fn enabled(self) -> bool {
        self <= Self::selected()
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Generic => "generic",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

impl std::str::FromStr for Isa {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "generic" => Ok(Isa::Generic),
            "avx2" => Ok(Isa::Avx2),
            "avx512" => Ok(Isa::Avx512),
            o => Err(format!("unknown instruction set {o:?} (generic, avx2, avx512)")),
        }
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_selection_never_exceeds_the_cpu_and_names_round_trip() {
        assert!(Isa::selected() <= Isa::best());
        assert!(Isa::Generic.available() && Isa::Generic.enabled());
        for i in [Isa::Generic, Isa::Avx2, Isa::Avx512] {
            assert_eq!(i.name().parse::<Isa>().unwrap(), i);
            assert_eq!(i.enabled(), i <= Isa::selected());
        }
        assert!("sse".parse::<Isa>().is_err());
    }
}
