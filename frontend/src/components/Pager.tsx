import type { ReactNode } from "react";

interface Props {
  /** Index of the first item shown. */
  offset: number;
  pageSize: number;
  /** How many items the page shown holds; a short page is the last. */
  count: number;
  onOffset: (offset: number) => void;
  olderTestId?: string;
  /** Shown between the buttons (e.g. which items these are). */
  children?: ReactNode;
}

/** "← newer" and "older →" over a list the backend sends newest first, a page at a time. */
export function Pager({ offset, pageSize, count, onOffset, olderTestId, children }: Props) {
  return (
    <div className="pager">
      <button
        type="button"
        disabled={offset === 0}
        onClick={() => onOffset(Math.max(0, offset - pageSize))}
      >
        ← newer
      </button>
      {children}
      <button
        type="button"
        data-testid={olderTestId}
        disabled={count < pageSize}
        onClick={() => onOffset(offset + pageSize)}
      >
        older →
      </button>
    </div>
  );
}
