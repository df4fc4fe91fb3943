// TEMPORARY brute-force stand-in until the cell-grid module lands.
use crate::domain::{Domain, Vector};
#[derive(Clone, Debug, Default)]
pub struct NeighbourList {
    pub offsets: Vec<usize>,
    pub indices: Vec<u32>,
}
impl NeighbourList {
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }
}
pub struct CellGrid<const D: usize> {
    order: Vec<u32>,
}
impl<const D: usize> Default for CellGrid<D> {
    fn default() -> Self {
        Self::new()
    }
}
impl<const D: usize> CellGrid<D> {
    pub fn new() -> Self {
        Self { order: vec![] }
    }
    pub fn build(&mut self, x: &[Vector<D>], _r: f64, _d: &Domain<D>) {
        self.order = (0..x.len() as u32).collect();
    }
    pub fn cell_order(&self) -> &[u32] {
        &self.order
    }
}
pub fn build_lists<const D: usize>(
    _g: &mut CellGrid<D>,
    x: &[Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
    out: &mut NeighbourList,
) {
    *out = brute_force(x, radius, domain);
}
pub fn brute_force<const D: usize>(
    x: &[Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
) -> NeighbourList {
    let mut l = NeighbourList {
        offsets: vec![0],
        indices: vec![],
    };
    for i in 0..x.len() {
        for j in 0..x.len() {
            if i != j && domain.separation(&x[i], &x[j]).norm() < radius[i].max(radius[j]) {
                l.indices.push(j as u32);
            }
        }
        l.offsets.push(l.indices.len());
    }
    l
}
