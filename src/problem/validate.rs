//! Structural checks that need the whole model: duplicates, zero length,
//! supports, connectivity to ground.

use std::collections::HashMap;
use std::path::Path;

use super::{dist, Problem, ProblemError};

/// Elements shorter than this (metres) are rejected as zero-length.
pub const MIN_ELEMENT_LENGTH_M: f64 = 1e-6;

/// Checks what a reader cannot check field by field.
pub fn validate_structure(p: &Problem, file: &Path) -> Result<(), ProblemError> {
    let structure = |reason: String| ProblemError::Structure {
        file: file.to_path_buf(),
        reason,
    };
    if p.nodes.is_empty() {
        return Err(ProblemError::field(file, "node_list", "is empty"));
    }
    if p.elements.is_empty() {
        return Err(ProblemError::field(file, "element_list", "is empty"));
    }
    let mut seen: HashMap<(usize, usize), usize> = HashMap::new();
    for (i, e) in p.elements.iter().enumerate() {
        let [a, b] = e.nodes;
        if a == b {
            return Err(ProblemError::field(
                file,
                format!("element_list[{i}].end_node_ids"),
                format!("zero-length element: both ends are node {a}"),
            ));
        }
        let len = dist(p.nodes[a].position_m, p.nodes[b].position_m);
        if len < MIN_ELEMENT_LENGTH_M {
            return Err(ProblemError::field(
                file,
                format!("element_list[{i}].end_node_ids"),
                format!("zero-length element: nodes {a} and {b} coincide ({len:.3e} m apart)"),
            ));
        }
        if let Some(j) = seen.insert((a.min(b), a.max(b)), i) {
            return Err(ProblemError::field(
                file,
                format!("element_list[{i}].end_node_ids"),
                format!("duplicate element: element {j} already joins nodes {a} and {b}"),
            ));
        }
    }
    if !p.nodes.iter().any(|n| n.is_grounded) {
        return Err(ProblemError::field(
            file,
            "node_list",
            "no ground node (no node has is_grounded = 1)",
        ));
    }
    let floating = elements_not_connected_to_ground(p);
    if !floating.is_empty() {
        let shown: Vec<String> = floating.iter().take(10).map(|e| e.to_string()).collect();
        return Err(structure(format!(
            "{} element(s) are not connected to any ground node: {}{}",
            floating.len(),
            shown.join(", "),
            if floating.len() > 10 { ", …" } else { "" }
        )));
    }
    Ok(())
}

/// Elements of the complete structure with no path to a ground node.
pub fn elements_not_connected_to_ground(p: &Problem) -> Vec<usize> {
    let mut uf = UnionFind::new(p.nodes.len());
    for e in &p.elements {
        uf.union(e.nodes[0], e.nodes[1]);
    }
    let mut grounded_root = vec![false; p.nodes.len()];
    for g in p.ground_nodes() {
        let r = uf.find(g);
        grounded_root[r] = true;
    }
    (0..p.elements.len())
        .filter(|&i| !grounded_root[uf.find(p.elements[i].nodes[0])])
        .collect()
}

/// Disjoint sets with path halving; used for ground connectivity.
#[derive(Clone, Debug)]
pub struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    pub fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
        }
    }
    pub fn reset(&mut self) {
        for (i, p) in self.parent.iter_mut().enumerate() {
            *p = i as u32;
        }
    }
    pub fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] as usize != x {
            let gp = self.parent[self.parent[x] as usize];
            self.parent[x] = gp;
            x = gp as usize;
        }
        x
    }
    pub fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb) as u32;
        }
    }
}
