//! `vo-eval table` and `vo-eval baselines`: many estimates at once, as markdown or JSON.

use super::*;

pub(crate) fn cmd_table(
    gt_dir: &Path,
    est_dirs: &[PathBuf],
    seqs: &[String],
    mode: Alignment,
    arith: kitti::Arithmetic,
    json: bool,
) -> Result<()> {
    if seqs.is_empty() {
        bail!("--seqs is empty");
    }
    let names: Vec<String> = est_dirs
        .iter()
        .map(|d| {
            d.file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| d.display().to_string())
        })
        .collect();
    // results[method][seq]
    let mut results: Vec<Vec<KittiResult>> = Vec::new();
    for dir in est_dirs {
        let mut per = Vec::new();
        for s in seqs {
            let (r, _, _, _) = evaluate_files(
                &gt_dir.join(format!("{s}.txt")),
                &dir.join(format!("{s}.txt")),
                mode,
                arith,
            )?;
            per.push(r);
        }
        results.push(per);
    }
    let combined: Vec<kitti::MultiSequence> = results
        .iter()
        .map(|per| kitti::combine(&per.iter().collect::<Vec<_>>()).expect("at least one sequence"))
        .collect();
    if json {
        print_table_json(&names, seqs, &results, &combined)
    } else {
        print_table(&names, seqs, &results, &combined);
        println!("\nalignment: {mode}; t_rel, r_rel over 100..800 m segments (KITTI devkit)");
        Ok(())
    }
}

/// The table as JSON: per method its sequences and their combination.
pub(crate) fn print_table_json(
    names: &[String],
    seqs: &[String],
    results: &[Vec<KittiResult>],
    combined: &[kitti::MultiSequence],
) -> Result<()> {
    let v: Vec<serde_json::Value> = names
            .iter()
            .zip(results)
            .zip(combined)
            .map(|((n, per), c)| {
                serde_json::json!({
                    "name": n,
                    "sequences": seqs.iter().zip(per).map(|(s, r)| serde_json::json!({
                        "seq": s, "t_rel_pct": r.t_rel_pct, "r_rel_deg_per_100m": r.r_rel_deg_per_100m, "segments": r.segments
                    })).collect::<Vec<_>>(),
                    "combined": c,
                })
            })
            .collect();
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

/// The table as markdown: a row per sequence, then the mean and the pooled (devkit) rows.
pub(crate) fn print_table(
    names: &[String],
    seqs: &[String],
    results: &[Vec<KittiResult>],
    combined: &[kitti::MultiSequence],
) {
    let mut head = String::from("| Seq |");
    let mut rule = String::from("|---|");
    for n in names {
        head.push_str(&format!(" {n} t_rel (%) | {n} r_rel (deg/100m) |"));
        rule.push_str("---:|---:|");
    }
    println!("{head}\n{rule}");
    for (k, s) in seqs.iter().enumerate() {
        let mut row = format!("| {s} |");
        for per in results {
            row.push_str(&format!(
                " {:.2} | {:.2} |",
                per[k].t_rel_pct, per[k].r_rel_deg_per_100m
            ));
        }
        println!("{row}");
    }
    let mut mean = String::from("| Mean (of sequences) |");
    let mut pooled = String::from("| Pooled (devkit stats.txt) |");
    for c in combined {
        mean.push_str(&format!(
            " {:.2} | {:.2} |",
            c.mean_t_rel_pct, c.mean_r_rel_deg_per_100m
        ));
        pooled.push_str(&format!(
            " {:.2} | {:.2} |",
            c.pooled_t_rel_pct, c.pooled_r_rel_deg_per_100m
        ));
    }
    println!("{mean}\n{pooled}");
}

pub(crate) fn cmd_baselines(gt: &Path, est: &[String], json: bool) -> Result<()> {
    let mut estimates = Vec::new();
    for e in est {
        let (name, file) = e.split_once('=').unwrap_or((e, e));
        let poses = vo_io::poses::read_kitti(Path::new(file))?.poses;
        estimates.push((name.to_string(), poses));
    }
    let n = estimates.iter().map(|(_, p)| p.len()).min().unwrap_or(0);
    let all = vo_io::poses::read_kitti(gt)?.poses;
    if n < 2 || all.len() < n {
        bail!("{}: {} poses; the estimates have {n}", gt.display(), all.len());
    }
    let first = all[0];
    let g: Vec<_> = all[..n]
        .iter()
        .map(|p| vo_io::geometry::relative_pose(&first, p))
        .collect();
    for (name, p) in &mut estimates {
        if p.len() != n {
            bail!("{name}: {} poses where the others have {n}", p.len());
        }
    }
    let rows = vo_eval::baselines::table(&g, &estimates)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!("| estimate ({n} frames) | distance travelled | APE, no alignment | APE, Sim(3) |");
    println!("| --- | ---: | ---: | ---: |");
    for r in rows {
        let sim3 = r.ape_sim3_m.map_or("n/a".into(), |v| format!("{v:.2} m"));
        println!("| {} | {:.1} m | {:.2} m | {sim3} |", r.name, r.distance_m, r.ape_m);
    }
    Ok(())
}
