use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

use super::{invalid, ScenarioError};

/// Kinds of undirected communication graph (model.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TopologyKind {
    /// UAV 1 linked to every other UAV — the paper's graph for N = 3.
    Star,
    /// i — i+1.
    Line,
    /// A line closed into a cycle.
    Ring,
    /// Every pair linked.
    Complete,
    /// A seeded random spanning tree plus random extra edges (connected by construction).
    Random,
    /// The explicit `edges` list.
    Edges,
    /// The explicit symmetric `matrix` of weights `a_ij`.
    Matrix,
}

impl FromStr for TopologyKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "star" => Self::Star,
            "line" => Self::Line,
            "ring" => Self::Ring,
            "complete" => Self::Complete,
            "random" => Self::Random,
            "edges" => Self::Edges,
            "matrix" => Self::Matrix,
            _ => return Err(format!("unknown topology '{s}' (expected star, line, ring, complete, random; edges/matrix need a scenario file)")),
        })
    }
}

/// One undirected weighted edge `(i, j, a_ij)`, UAV ids 1-based.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Edge(pub u32, pub u32, pub f64);

/// The graph description of a scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topology {
    pub kind: TopologyKind,
    /// `random`: expected number of extra edges per UAV on top of the spanning tree.
    pub extra_degree: f64,
    /// `edges`: the edge list.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub edges: Vec<Edge>,
    /// `matrix`: the N×N weights.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub matrix: Option<Vec<Vec<f64>>>,
}

impl Default for Topology {
    fn default() -> Self {
        Self {
            kind: TopologyKind::Star,
            extra_degree: 2.0,
            edges: vec![],
            matrix: None,
        }
    }
}

/// A validated, connected, undirected graph with its Laplacian's largest eigenvalue.
#[derive(Clone, Debug, PartialEq)]
pub struct Graph {
    pub n: usize,
    /// `neighbours[i]`: `(j, a_ij)` for UAV `i + 1`, ids 1-based, `a_ij > 0`.
    pub neighbours: Vec<Vec<(u32, f64)>>,
    /// `λ_max(𝓛)` (§3, §9.6).
    pub lambda_max: f64,
}

impl Graph {
    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.neighbours.iter().map(Vec::len).sum::<usize>() / 2
    }
}

/// The most undirected edges a generated graph may have (a complete graph of ≈ 4500 UAVs):
/// every edge is two subscriptions across processes and two neighbour entries in the controller.
pub const MAX_EDGES: usize = 10_000_000;

/// One UAV's links while the graph is built: neighbour index (0-based) → weight `a_ij > 0`,
/// in index order.
type Row = std::collections::BTreeMap<usize, f64>;

impl Topology {
    /// Builds and validates the graph of `n` UAVs. Memory is O(N + edges): the rows hold
    /// only the links (a later link of the same pair replaces the earlier weight), so a ring
    /// of 10 000 UAVs does not allocate a 10 000 × 10 000 matrix.
    pub fn build(&self, n: usize, seed: u64) -> Result<Graph, ScenarioError> {
        self.check_size(n)?;
        let mut w: Vec<Row> = vec![Row::new(); n];
        match self.kind {
            TopologyKind::Star => (1..n).for_each(|j| link(&mut w, 0, j, 1.0)),
            TopologyKind::Line => (1..n).for_each(|j| link(&mut w, j - 1, j, 1.0)),
            TopologyKind::Ring => {
                (1..n).for_each(|j| link(&mut w, j - 1, j, 1.0));
                if n > 2 {
                    link(&mut w, n - 1, 0, 1.0);
                }
            }
            TopologyKind::Complete => (0..n).for_each(|i| (i + 1..n).for_each(|j| link(&mut w, i, j, 1.0))),
            TopologyKind::Random => self.random_links(&mut w, seed)?,
            TopologyKind::Edges => self.edge_links(&mut w)?,
            TopologyKind::Matrix => self.matrix_links(&mut w)?,
        }
        if !connected(&w) {
            return Err(invalid(
                "topology",
                format!("the {:?} graph of {n} UAVs is not connected", self.kind).to_lowercase(),
            ));
        }
        let neighbours = w
            .iter()
            .map(|row| row.iter().map(|(&j, &a)| (j as u32 + 1, a)).collect())
            .collect();
        Ok(Graph {
            n,
            neighbours,
            lambda_max: match closed_form_lambda_max(self.kind, n) {
                Some(l) if n > EXACT_UP_TO => l,
                _ => lambda_max(&w),
            },
        })
    }

    /// Refuses a generated graph of more than [`MAX_EDGES`] edges (expected, for `random`)
    /// before any of it is built.
    fn check_size(&self, n: usize) -> Result<(), ScenarioError> {
        let pairs = n as f64 * (n as f64 - 1.0) / 2.0;
        let edges = match self.kind {
            TopologyKind::Complete => pairs,
            TopologyKind::Random => (n as f64 - 1.0) + (self.extra_degree.max(0.0) * n as f64 / 2.0).min(pairs),
            _ => 0.0,
        };
        if edges > MAX_EDGES as f64 {
            return Err(invalid(
                "topology",
                format!(
                    "a {} graph of {n} UAVs has about {edges:.3e} edges; at most {MAX_EDGES} are supported",
                    format!("{:?}", self.kind).to_lowercase()
                ),
            ));
        }
        Ok(())
    }

    /// `random`: a seeded random spanning tree, then every other pair with the probability
    /// that gives `extra_degree` extra edges per UAV on average.
    fn random_links(&self, w: &mut [Row], seed: u64) -> Result<(), ScenarioError> {
        let n = w.len();
        if !(self.extra_degree.is_finite() && self.extra_degree >= 0.0) {
            return Err(invalid(
                "topology.extra_degree",
                format!("must be ≥ 0 and finite (got {})", self.extra_degree),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for j in 1..n {
            let i = rng.gen_range(0..j);
            link(w, i, j, 1.0);
        }
        let p = if n > 1 {
            (self.extra_degree / (n as f64 - 1.0)).min(1.0)
        } else {
            0.0
        };
        for i in 0..n {
            for j in i + 1..n {
                if rng.gen::<f64>() < p {
                    link(w, i, j, 1.0);
                }
            }
        }
        Ok(())
    }

    /// `edges`: each edge joins two different UAVs with a positive weight, once.
    fn edge_links(&self, w: &mut [Row]) -> Result<(), ScenarioError> {
        let n = w.len();
        if self.edges.is_empty() && n > 1 {
            return Err(invalid(
                "topology.edges",
                "kind = \"edges\" needs a non-empty edge list",
            ));
        }
        for (k, &Edge(a, b, weight)) in self.edges.iter().enumerate() {
            let field = format!("topology.edges[{k}]");
            if a < 1 || b < 1 || a as usize > n || b as usize > n || a == b {
                return Err(invalid(
                    field,
                    format!("({a}, {b}) must join two different UAVs in 1..={n}"),
                ));
            }
            if !(weight.is_finite() && weight > 0.0) {
                return Err(invalid(field, format!("weight must be > 0 and finite (got {weight})")));
            }
            let (i, j) = (a as usize - 1, b as usize - 1);
            if w[i].contains_key(&j) {
                // Which weight would win is not the user's intent to guess.
                return Err(invalid(field, format!("({a}, {b}) repeats an earlier edge")));
            }
            link(w, i, j, weight);
        }
        Ok(())
    }

    /// `matrix`: an N×N symmetric matrix of finite non-negative weights with a zero diagonal.
    #[allow(clippy::needless_range_loop)] // a[i][j] against a[j][i]
    fn matrix_links(&self, w: &mut [Row]) -> Result<(), ScenarioError> {
        let n = w.len();
        let Some(m) = &self.matrix else {
            return Err(invalid("topology.matrix", "kind = \"matrix\" needs a matrix"));
        };
        if m.len() != n || m.iter().any(|r| r.len() != n) {
            return Err(invalid("topology.matrix", format!("must be {n}×{n}")));
        }
        for i in 0..n {
            for j in 0..n {
                let (a, b) = (m[i][j], m[j][i]);
                if !(a.is_finite() && a >= 0.0) {
                    return Err(invalid(
                        "topology.matrix",
                        format!("weight a[{}][{}] must be ≥ 0 and finite (got {a})", i + 1, j + 1),
                    ));
                }
                if a != b {
                    return Err(invalid(
                        "topology.matrix",
                        format!(
                            "must be symmetric (a[{}][{}] = {a} ≠ a[{}][{}] = {b})",
                            i + 1,
                            j + 1,
                            j + 1,
                            i + 1
                        ),
                    ));
                }
            }
            if m[i][i] != 0.0 {
                return Err(invalid(
                    "topology.matrix",
                    format!("diagonal a[{0}][{0}] must be 0", i + 1),
                ));
            }
        }
        for (i, row) in m.iter().enumerate() {
            for (j, &a) in row.iter().enumerate() {
                if a > 0.0 {
                    w[i].insert(j, a);
                }
            }
        }
        Ok(())
    }
}

/// Links UAVs `i` and `j` (0-based) with weight `a` both ways.
fn link(w: &mut [Row], i: usize, j: usize, a: f64) {
    w[i].insert(j, a);
    w[j].insert(i, a);
}

fn connected(w: &[Row]) -> bool {
    let n = w.len();
    let mut seen = vec![false; n];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(i) = stack.pop() {
        for &j in w[i].keys() {
            if !seen[j] {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    seen.iter().all(|&s| s)
}

/// Up to this many UAVs `λ_max` comes from the dense symmetric eigensolver.
const EXACT_UP_TO: usize = 300;

/// `λ_max(𝓛)` of the unit-weight generated graphs in closed form: star and complete `N`,
/// ring `2 − 2cos(2π⌊N/2⌋/N)`, line `2 − 2cos(π(N−1)/N)`. Used above [`EXACT_UP_TO`], where
/// the power iteration converges slowly on rings and lines (1.3e-5 relative at N = 1000).
fn closed_form_lambda_max(kind: TopologyKind, n: usize) -> Option<f64> {
    use std::f64::consts::PI;
    let nf = n as f64;
    match kind {
        TopologyKind::Star | TopologyKind::Complete if n >= 2 => Some(nf),
        TopologyKind::Ring if n >= 3 => Some(2.0 - 2.0 * (2.0 * PI * (n / 2) as f64 / nf).cos()),
        TopologyKind::Line if n >= 2 => Some(2.0 - 2.0 * (PI * (nf - 1.0) / nf).cos()),
        _ => None,
    }
}

/// Largest eigenvalue of the Laplacian `𝓛 = diag(Σ_j a_ij) − A`: exact (symmetric
/// eigensolver) up to 300 UAVs, power iteration beyond (20 000 rounds at most: its Rayleigh
/// quotient is within 2e-11 relative on the random graph of 1000, but only 1.3e-5 on a ring,
/// where the top eigenvalues crowd together — hence [`closed_form_lambda_max`]).
fn lambda_max(w: &[Row]) -> f64 {
    let n = w.len();
    if n < 2 {
        return 0.0;
    }
    // Degrees summed in column order, as the dense sum over a row did (its zeros add nothing).
    let deg: Vec<f64> = w.iter().map(|r| r.values().sum()).collect();
    if n <= EXACT_UP_TO {
        let lap = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                deg[i]
            } else {
                -w[i].get(&j).copied().unwrap_or(0.0)
            }
        });
        let ev = lap.symmetric_eigenvalues();
        let m = ev.iter().cloned().fold(f64::MIN, f64::max);
        // Snap to the nearest integer when the eigensolver is that close (e.g. 3 for the star).
        return if (m - m.round()).abs() < 1e-9 { m.round() } else { m };
    }
    // Sparse power iteration on 𝓛 (PSD, so it converges to λ_max).
    let adj: Vec<Vec<(usize, f64)>> = w.iter().map(|r| r.iter().map(|(&j, &a)| (j, a)).collect()).collect();
    let mut x: Vec<f64> = (0..n)
        .map(|i| 1.0 + (i % 7) as f64 * 0.1 - (i % 3) as f64 * 0.3)
        .collect();
    let mut y = vec![0.0; n];
    let mut lambda = 0.0;
    for _ in 0..20000 {
        for i in 0..n {
            y[i] = deg[i] * x[i] - adj[i].iter().map(|&(j, a)| a * x[j]).sum::<f64>();
        }
        let xx: f64 = x.iter().map(|v| v * v).sum();
        let next = x.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>() / xx;
        let norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            break;
        }
        x.iter_mut().zip(&y).for_each(|(a, b)| *a = b / norm);
        let done = (next - lambda).abs() <= 1e-12 * next.abs();
        lambda = next;
        if done {
            break;
        }
    }
    lambda
}

#[cfg(test)]
mod tests {
    use super::*;

    fn topo(kind: TopologyKind) -> Topology {
        Topology {
            kind,
            ..Topology::default()
        }
    }

    #[test]
    fn large_sparse_graphs_build_and_dense_giants_are_refused() {
        let g = topo(TopologyKind::Ring).build(20_000, 0).unwrap();
        assert_eq!(g.edge_count(), 20_000);
        assert_eq!(g.neighbours[0], vec![(2, 1.0), (20_000, 1.0)]);
        assert_eq!(g.lambda_max, 4.0);
        let Err(e) = topo(TopologyKind::Complete).build(5_000, 0) else {
            panic!("a complete graph of 5000 UAVs should be refused");
        };
        let m = e.to_string();
        assert!(m.contains("complete graph of 5000 UAVs has about 1.250e7 edges"), "{m}");
        assert!(topo(TopologyKind::Complete).build(1_000, 0).is_ok());
        let dense = Topology {
            kind: TopologyKind::Random,
            extra_degree: 1e9,
            ..Topology::default()
        };
        assert!(dense.build(5_000, 1).is_err());
    }

    #[test]
    fn paper_star_laplacian() {
        let g = topo(TopologyKind::Star).build(3, 0).unwrap();
        assert_eq!(g.neighbours[0], vec![(2, 1.0), (3, 1.0)]);
        assert_eq!(g.neighbours[1], vec![(1, 1.0)]);
        assert_eq!(g.lambda_max, 3.0);
    }

    #[test]
    fn kinds_have_expected_edges() {
        assert_eq!(topo(TopologyKind::Line).build(5, 0).unwrap().edge_count(), 4);
        assert_eq!(topo(TopologyKind::Ring).build(5, 0).unwrap().edge_count(), 5);
        assert_eq!(topo(TopologyKind::Complete).build(5, 0).unwrap().edge_count(), 10);
        let ring = topo(TopologyKind::Ring).build(10, 0).unwrap();
        assert!((ring.lambda_max - 4.0).abs() < 1e-9);
    }

    #[test]
    fn random_is_connected_and_seeded() {
        for seed in 0..20 {
            let a = topo(TopologyKind::Random).build(30, seed).unwrap();
            let b = topo(TopologyKind::Random).build(30, seed).unwrap();
            assert_eq!(a, b);
            assert!(a.edge_count() >= 29);
        }
        assert_ne!(
            topo(TopologyKind::Random).build(30, 1).unwrap(),
            topo(TopologyKind::Random).build(30, 2).unwrap()
        );
    }

    #[test]
    fn power_iteration_matches_eigensolver() {
        // A random graph above the eigensolver's range, against the dense eigensolver.
        let n = 400;
        let g = topo(TopologyKind::Random).build(n, 3).unwrap();
        let lap = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            let row = &g.neighbours[i];
            if i == j {
                row.iter().map(|e| e.1).sum()
            } else {
                -row.iter().find(|e| e.0 as usize == j + 1).map_or(0.0, |e| e.1)
            }
        });
        let exact = lap.symmetric_eigenvalues().iter().copied().fold(f64::MIN, f64::max);
        assert!(
            (g.lambda_max - exact).abs() < 1e-9 * exact,
            "{} against {exact}",
            g.lambda_max
        );
        // Rings and lines above it take the closed form: a 400-ring has λ_max = 4 exactly.
        assert_eq!(topo(TopologyKind::Ring).build(400, 0).unwrap().lambda_max, 4.0);
    }
    #[test]
    fn closed_forms_match_the_eigensolver() {
        for kind in [
            TopologyKind::Star,
            TopologyKind::Complete,
            TopologyKind::Ring,
            TopologyKind::Line,
        ] {
            for n in [2, 3, 4, 7, 10, 31, 100] {
                let exact = topo(kind).build(n, 0).unwrap().lambda_max;
                let Some(closed) = closed_form_lambda_max(kind, n) else {
                    assert!(kind == TopologyKind::Ring && n == 2);
                    continue;
                };
                assert!(
                    (closed - exact).abs() <= 1e-9 * exact,
                    "{kind:?} N = {n}: {closed} against {exact}"
                );
            }
        }
    }
    #[test]
    fn a_repeated_edge_is_refused() {
        let t = Topology {
            kind: TopologyKind::Edges,
            edges: vec![Edge(1, 2, 1.0), Edge(2, 3, 1.0), Edge(2, 1, 2.0)],
            ..Topology::default()
        };
        let m = t.build(3, 0).unwrap_err().to_string();
        assert!(
            m.contains("topology.edges[2]") && m.contains("(2, 1) repeats an earlier edge"),
            "{m}"
        );
    }
}
