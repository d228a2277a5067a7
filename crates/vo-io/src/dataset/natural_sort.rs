//! Natural order: `frame9.png` < `frame10.png`; digit runs compare by value.

use std::cmp::Ordering;

pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (mut x, mut y) = (a.as_bytes(), b.as_bytes());
    loop {
        match (x.first(), y.first()) {
            (None, None) => return a.cmp(b),
            (None, Some(_)) => return Ordering::Less,
            (Some(_), None) => return Ordering::Greater,
            (Some(ca), Some(cb)) if ca.is_ascii_digit() && cb.is_ascii_digit() => {
                let na = x.iter().take_while(|c| c.is_ascii_digit()).count();
                let nb = y.iter().take_while(|c| c.is_ascii_digit()).count();
                let (da, db) = (trim_zeros(&x[..na]), trim_zeros(&y[..nb]));
                let ord = da.len().cmp(&db.len()).then_with(|| da.cmp(db));
                if ord != Ordering::Equal {
                    return ord;
                }
                x = &x[na..];
                y = &y[nb..];
            }
            (Some(ca), Some(cb)) => {
                if ca != cb {
                    return ca.cmp(cb);
                }
                x = &x[1..];
                y = &y[1..];
            }
        }
    }
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let z = d.iter().take_while(|c| **c == b'0').count();
    &d[z..]
}

pub fn natural_sort(names: &mut [String]) {
    names.sort_by(|a, b| natural_cmp(a, b));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_numbers_by_value() {
        let mut v: Vec<String> = [
            "f10.png",
            "f9.png",
            "f0100.png",
            "f099.png",
            "a.png",
            "f9b.png",
            "f09.png",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        natural_sort(&mut v);
        assert_eq!(
            v,
            [
                "a.png",
                "f09.png",
                "f9.png",
                "f9b.png",
                "f10.png",
                "f099.png",
                "f0100.png"
            ]
        );
        assert_eq!(natural_cmp("000001.png", "000002.png"), Ordering::Less);
        assert_eq!(natural_cmp("cam_2.jpg", "cam_12.jpg"), Ordering::Less);
    }
}
