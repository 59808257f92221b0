//! Paged tables (evaluations, audit trail): loading a page and linking the others.

use std::borrow::Borrow;

/// One page of rows and where it sits.
#[derive(Debug)]
pub struct Page<T> {
    /// The rows of the page.
    pub rows: Vec<T>,
    /// All matching rows.
    pub total: i64,
    /// The page shown, from 1.
    pub page: i64,
    /// How many pages there are, at least 1.
    pub pages: i64,
}

/// Loads page `requested` (from 1) of `size` rows through `fetch(limit, offset)`, which answers
/// the rows and the number of all matching rows. A page past the end (after discarding the last
/// row of the last page, an old link, a hand-typed number) shows the last page instead.
pub async fn load<T, E, F, Fut>(requested: i64, size: i64, mut fetch: F) -> Result<Page<T>, E>
where
    F: FnMut(i64, i64) -> Fut,
    Fut: Future<Output = Result<(Vec<T>, i64), E>>,
{
    let (mut rows, mut total) = fetch(size, (requested - 1) * size).await?;
    let pages = ((total + size - 1) / size).max(1);
    let mut page = requested;
    if page > pages {
        page = pages;
        (rows, total) = fetch(size, (page - 1) * size).await?;
    }
    Ok(Page {
        rows,
        total,
        page,
        pages,
    })
}

/// The links of a paged table: its path, its filter and the page shown.
#[derive(Clone, Debug)]
pub struct Pager {
    /// The page shown, from 1.
    pub page: i64,
    /// How many pages there are, at least 1.
    pub pages: i64,
    base: &'static str,
    query: String,
}

impl Pager {
    /// The pager of table `base` (a path) filtered by `query` (a query string without the page).
    pub fn new<T>(base: &'static str, query: String, page: &Page<T>) -> Pager {
        Pager {
            page: page.page,
            pages: page.pages,
            base,
            query,
        }
    }

    /// URL of page `p` with the current filter.
    pub fn page_url(&self, p: impl Borrow<i64>) -> String {
        let p = *p.borrow();
        if self.query.is_empty() {
            format!("{}?page={p}", self.base)
        } else {
            format!("{}?{}&page={p}", self.base, self.query)
        }
    }

    /// Page numbers to link: first, last and a window around the current one (0 = gap).
    pub fn page_links(&self) -> Vec<i64> {
        let mut out = Vec::new();
        for p in 1..=self.pages {
            if p == 1 || p == self.pages || (p - self.page).abs() <= 2 {
                out.push(p);
            } else if out.last() != Some(&0) {
                out.push(0);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pager(page: i64, pages: i64, query: &str) -> Pager {
        Pager {
            page,
            pages,
            base: "/t",
            query: query.into(),
        }
    }

    #[test]
    fn links_keep_the_filter_and_skip_far_pages() {
        assert_eq!(pager(1, 1, "").page_url(2), "/t?page=2");
        assert_eq!(pager(1, 1, "a=b").page_url(2), "/t?a=b&page=2");
        assert_eq!(pager(6, 12, "").page_links(), [1, 0, 4, 5, 6, 7, 8, 0, 12]);
        assert_eq!(pager(1, 3, "").page_links(), [1, 2, 3]);
    }

    #[tokio::test]
    async fn a_page_past_the_end_shows_the_last_one() {
        let rows: Vec<i64> = (1..=7).collect();
        let fetch = |limit: i64, offset: i64| {
            let page: Vec<i64> = rows
                .iter()
                .copied()
                .skip(offset as usize)
                .take(limit as usize)
                .collect();
            async move { Ok::<_, ()>((page, 7)) }
        };
        let p = load(9, 3, fetch).await.unwrap();
        assert_eq!((p.page, p.pages, p.total), (3, 3, 7));
        assert_eq!(p.rows, [7]);
        let p = load(2, 3, fetch).await.unwrap();
        assert_eq!((p.page, p.rows), (2, vec![4, 5, 6]));
    }
}
