//! A small compressed-sparse-row matrix of subdivision weights. Rows are output points, columns
//! input points; applying it to a point list is the whole cost of posing a subdivided surface.

use crate::mesh::Point;

#[derive(Clone, Debug, PartialEq)]
pub struct Csr {
    pub rows: usize,
    pub cols: usize,
    pub row_ptr: Vec<u32>,
    pub col: Vec<u32>,
    pub val: Vec<f64>,
}

impl Csr {
    pub fn identity(n: usize) -> Self {
        Csr {
            rows: n,
            cols: n,
            row_ptr: (0..=n as u32).collect(),
            col: (0..n as u32).collect(),
            val: vec![1.0; n],
        }
    }

    /// Builds from rows of (column, weight); duplicate columns in a row are summed.
    pub fn from_rows(cols: usize, rows: &[Vec<(u32, f64)>]) -> Self {
        let mut m = Csr {
            rows: rows.len(),
            cols,
            row_ptr: Vec::with_capacity(rows.len() + 1),
            col: Vec::new(),
            val: Vec::new(),
        };
        m.row_ptr.push(0);
        let mut scratch: Vec<(u32, f64)> = Vec::new();
        for r in rows {
            scratch.clear();
            scratch.extend_from_slice(r);
            scratch.sort_unstable_by_key(|e| e.0);
            let mut last: Option<u32> = None;
            for &(c, w) in &scratch {
                debug_assert!((c as usize) < cols);
                if last == Some(c) {
                    *m.val.last_mut().unwrap() += w;
                } else {
                    m.col.push(c);
                    m.val.push(w);
                    last = Some(c);
                }
            }
            m.row_ptr.push(m.col.len() as u32);
        }
        m
    }

    pub fn nnz(&self) -> usize {
        self.val.len()
    }

    pub fn row(&self, r: usize) -> impl Iterator<Item = (u32, f64)> + '_ {
        let (a, b) = (self.row_ptr[r] as usize, self.row_ptr[r + 1] as usize);
        self.col[a..b]
            .iter()
            .copied()
            .zip(self.val[a..b].iter().copied())
    }

    /// out = self * x, for points.
    pub fn apply_into(&self, x: &[Point], out: &mut Vec<Point>) {
        assert_eq!(x.len(), self.cols, "sparse apply: wrong input length");
        out.clear();
        out.reserve(self.rows);
        for r in 0..self.rows {
            let (a, b) = (self.row_ptr[r] as usize, self.row_ptr[r + 1] as usize);
            let mut acc = Point::zeros();
            for k in a..b {
                acc += x[self.col[k] as usize] * self.val[k];
            }
            out.push(acc);
        }
    }

    /// The first `k` rows (e.g. a finer level's vertex points, which stand for the coarser
    /// level's vertices: subdivision orders them first).
    pub fn first_rows(&self, k: usize) -> Csr {
        let k = k.min(self.rows);
        let end = self.row_ptr[k] as usize;
        Csr {
            rows: k,
            cols: self.cols,
            row_ptr: self.row_ptr[..=k].to_vec(),
            col: self.col[..end].to_vec(),
            val: self.val[..end].to_vec(),
        }
    }

    pub fn apply(&self, x: &[Point]) -> Vec<Point> {
        let mut out = Vec::new();
        self.apply_into(x, &mut out);
        out
    }

    /// self * other (both CSR): composes two subdivision levels into one matrix.
    pub fn matmul(&self, other: &Csr) -> Csr {
        assert_eq!(self.cols, other.rows);
        let mut acc = vec![0.0f64; other.cols];
        let mut mark = vec![u32::MAX; other.cols];
        let mut touched: Vec<u32> = Vec::new();
        let mut out = Csr {
            rows: self.rows,
            cols: other.cols,
            row_ptr: vec![0],
            col: Vec::new(),
            val: Vec::new(),
        };
        for r in 0..self.rows {
            touched.clear();
            for (k, w) in self.row(r) {
                for (c, w2) in other.row(k as usize) {
                    if mark[c as usize] != r as u32 {
                        mark[c as usize] = r as u32;
                        acc[c as usize] = 0.0;
                        touched.push(c);
                    }
                    acc[c as usize] += w * w2;
                }
            }
            touched.sort_unstable();
            for &c in &touched {
                out.col.push(c);
                out.val.push(acc[c as usize]);
            }
            out.row_ptr.push(out.col.len() as u32);
        }
        out
    }

    /// The transpose, used to find which outputs a given input influences.
    pub fn transpose(&self) -> Csr {
        let mut count = vec![0u32; self.cols + 1];
        for &c in &self.col {
            count[c as usize + 1] += 1;
        }
        for i in 0..self.cols {
            count[i + 1] += count[i];
        }
        let mut next = count.clone();
        let mut col = vec![0u32; self.nnz()];
        let mut val = vec![0.0; self.nnz()];
        for r in 0..self.rows {
            for (c, w) in self.row(r) {
                let slot = next[c as usize] as usize;
                col[slot] = r as u32;
                val[slot] = w;
                next[c as usize] += 1;
            }
        }
        Csr {
            rows: self.cols,
            cols: self.rows,
            row_ptr: count,
            col,
            val,
        }
    }
}
