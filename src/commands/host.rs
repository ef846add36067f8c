//! The machine a benchmark ran on, in words, for its JSON: the same command takes ×2 longer
//! on one 2-core host than on another (BENCHMARKS.md), so a timing without its host cannot be
//! compared with another.

/// The CPU this process runs on, e.g. `AMD EPYC (family 26, model 2), AVX-512`, read from
/// `/proc/cpuinfo`; `unknown` where that cannot be read (not Linux).
pub fn cpu_description() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| describe_cpuinfo(&text))
        .unwrap_or_else(|| "unknown".to_string())
}

/// The first processor's model name, family and model number, and the widest x86 vector
/// extension it has, from the text of `/proc/cpuinfo`; `None` without a model name.
pub fn describe_cpuinfo(text: &str) -> Option<String> {
    let first = text.split("\n\n").next()?;
    let field = |key: &str| {
        first.lines().find_map(|line| {
            let (k, v) = line.split_once(':')?;
            (k.trim() == key).then(|| v.trim().to_string())
        })
    };
    let name = field("model name").filter(|n| !n.is_empty())?;
    let mut out = name;
    if let (Some(family), Some(model)) = (field("cpu family"), field("model")) {
        out.push_str(&format!(" (family {family}, model {model})"));
    }
    let flags = field("flags").unwrap_or_default();
    let has = |flag: &str| flags.split_whitespace().any(|f| f == flag);
    if has("avx512f") {
        out.push_str(", AVX-512");
    } else if has("avx2") {
        out.push_str(", AVX2");
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_CORES: &str = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 26\n\
        model\t\t: 2\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse2 avx2 avx512f\n\n\
        processor\t: 1\nmodel name\t: Other\n";

    #[test]
    fn names_the_first_processor_with_family_model_and_vectors() {
        assert_eq!(
            describe_cpuinfo(TWO_CORES).as_deref(),
            Some("AMD EPYC (family 26, model 2), AVX-512")
        );
    }

    #[test]
    fn names_avx2_alone_and_skips_missing_numbers() {
        let text = "model name\t: Intel(R) Xeon(R) CPU @ 2.00GHz\nflags\t: sse2 avx avx2\n";
        assert_eq!(
            describe_cpuinfo(text).as_deref(),
            Some("Intel(R) Xeon(R) CPU @ 2.00GHz, AVX2")
        );
    }

    #[test]
    fn no_model_name_is_none() {
        assert_eq!(describe_cpuinfo("processor\t: 0\nflags\t: avx2\n"), None);
        assert_eq!(describe_cpuinfo(""), None);
    }
}
