/**
 * Campaigns (issue 5): many concrete scenarios sampled from one logical scenario, run as a
 * batch, reported together. The backend does not serve them yet; this page says so, and is
 * where the campaign list, the new-campaign form and the campaign report will go.
 */
export function CampaignsView() {
  return (
    <main className="page">
      <section className="panel" aria-label="Campaigns" data-testid="campaigns">
        <h2>Campaigns</h2>
        <p className="muted" data-testid="campaigns-unavailable">
          Campaigns are not available yet: the backend does not serve them. Until then, queue runs
          one concrete scenario at a time (with a run count) on the Live page, and compare them in
          the History.
        </p>
      </section>
    </main>
  );
}
