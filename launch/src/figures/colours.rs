//! Colours of compared runs: each mechanism's from the registry, the palette for the rest.

use dstc_core::trigger::Registry;
use plotters::style::RGBColor;

use super::style::{BOUND, PALETTE};

/// One colour per run label: a label starting with a registered mechanism's name takes that
/// mechanism's colour (DSTCM red, DETCM blue, SETCM green, periodic black, none purple) if no
/// earlier label took it; other labels take the palette.
pub fn label_colors(labels: &[String]) -> Vec<RGBColor> {
    let mut known: Vec<(&str, RGBColor)> = Registry::builtin()
        .entries()
        .iter()
        .map(|e| {
            let [r, g, b] = e.meta().colour;
            (e.name(), RGBColor(r, g, b))
        })
        .collect();
    // The longest name first: a label is coloured by the most specific mechanism it names.
    known.sort_by_key(|(n, _)| std::cmp::Reverse(n.len()));
    let mut used: Vec<RGBColor> = Vec::new();
    let mut out = Vec::with_capacity(labels.len());
    for l in labels {
        let l = l.to_lowercase();
        let want = known.iter().find(|(k, _)| l.starts_with(k)).map(|(_, c)| *c);
        let c = match want {
            Some(c) if !used.contains(&c) => c,
            _ => PALETTE
                .iter()
                .chain(std::iter::once(&BOUND))
                .copied()
                .find(|c| !used.contains(c) && !known.iter().any(|(_, k)| k == c))
                .unwrap_or(PALETTE[out.len() % PALETTE.len()]),
        };
        used.push(c);
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::style::MAIN_RED;
    use super::*;

    #[test]
    fn figures_label_colors_are_distinct_and_keep_mechanism_colours() {
        let labels: Vec<String> = ["dstcm", "detcm", "detcm (σ₁ tuned)", "periodic", "x", "setcm"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let c = label_colors(&labels);
        assert_eq!(c[0], MAIN_RED);
        assert_eq!(c[1], RGBColor(31, 119, 180));
        for i in 0..c.len() {
            for j in 0..i {
                assert_ne!(c[i], c[j], "labels {i} and {j} share a colour");
            }
        }
    }
}
