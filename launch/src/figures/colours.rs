//! Colours: one per UAV (the same in every figure), the figures' fixed colours, and one per
//! compared run (each mechanism's from the registry, the palette for the rest).

use dstc_core::trigger::Registry;
use plotters::style::RGBColor;

/// Tableau-10: distinct, colour-blind-friendly enough, one per UAV (cycled beyond 10).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
pub const MAIN_RED: RGBColor = RGBColor(214, 39, 40);
pub const DARK_BLUE: RGBColor = RGBColor(31, 70, 180);
pub const GREEN: RGBColor = RGBColor(30, 140, 30);
/// Boundaries L, U when several UAVs share a panel.
pub const BOUND: RGBColor = RGBColor(40, 40, 40);
pub const ORANGE: RGBColor = RGBColor(230, 120, 0);

/// Colour of UAV `id` (1-based) — the same in every figure.
pub fn uav_color(id: u32) -> RGBColor {
    PALETTE[(id.max(1) as usize - 1) % PALETTE.len()]
}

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
