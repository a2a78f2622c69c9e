"""Every figure from the cached results (no solving)."""

from replication.common import FIGURES
from replication import fig1_initial_trajectory, fig2_optimized_trajectory, fig3_sum_rate, fig4_convergence


def main() -> None:
    print("figures:")
    for mod in (fig1_initial_trajectory, fig2_optimized_trajectory, fig3_sum_rate, fig4_convergence):
        mod.main()
        print(f"  {mod.__name__.split('.')[-1]}: written")
    from replication import fig_sweep, sweep_numbers

    table = sweep_numbers.load()
    if table is not None:  # the cached sweep table (make sweep); no solving here
        fig_sweep.make_all(table, FIGURES)
        print("  sweep figures: written from replication/sweep-results.parquet")


if __name__ == "__main__":
    main()
